"""seapick services."""
