"""Subcommands of ``snake`` that live in snake_bringup."""
