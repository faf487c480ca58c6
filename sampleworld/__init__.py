"""sampleworld: the synthetic TIAGo world: people who queue, talk and walk by, rendered into
RGB-D frames, laser scans and TF and written as a recording (``world``), with person sprites cut
out of real photographs by YOLOv8 (``sprites``). Above ``bags`` (it writes recordings) and
``perception`` (it cuts the sprites); the application imports it (docs/architecture.md)."""
