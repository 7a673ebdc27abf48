"""The 3D view: one viser server, a timeline per browser tab, recordings (docs/dashboard.md)."""
