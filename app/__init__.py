"""The application: wires :mod:`qlap` to :mod:`sim` (run loop, workers, SQLite log, viser view,
FastAPI app, experiment runner, CLI)."""
