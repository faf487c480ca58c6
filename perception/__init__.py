"""perception: people in the RGB-D head camera, placed on the floor (docs/architecture.md)."""
