"""`snake` subcommands of snake_hw."""
