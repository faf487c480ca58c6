"""bags: see DESIGN.md (not built yet)."""
