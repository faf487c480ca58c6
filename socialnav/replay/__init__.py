"""Replay: one recording (``recording``), folders of recordings in this process or in worker
processes (``collection``), what a summary was made from (``provenance``), a Ray cluster
(``cluster``). The contracts: docs/architecture.md, "Replay"."""
