"""perception: see DESIGN.md (not built yet)."""
