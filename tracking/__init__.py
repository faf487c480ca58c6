"""tracking: people tracked in the world frame with Kalman filters, and the memory of those out of
view, cleared where the lidar sees their spot free (``tracking.tracker``; docs/architecture.md)."""
