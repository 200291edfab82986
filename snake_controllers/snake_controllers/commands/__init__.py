"""``snake`` subcommands provided by snake_controllers."""
