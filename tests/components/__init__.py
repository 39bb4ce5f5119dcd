"""Small components used by the foundation tests (real processes, real Zenoh)."""
