"""seapick sim."""
