"""Launching and running trials, the trial supervisor, MCAP recording, and the snake command."""
