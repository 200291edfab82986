"""``snake`` subcommands provided by snake_analysis."""
