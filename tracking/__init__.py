"""tracking: see DESIGN.md (not built yet)."""
