"""seapick missions."""
