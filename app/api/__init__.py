"""The REST API (docs/design.md): one thin router per resource.

Routers read the log through a connection per request and ask the run manager
(:class:`app.runs.manager.RunManager`) to start, stop and delete runs; they never touch processes.
"""
