"""calib: see DESIGN.md (not built yet)."""
