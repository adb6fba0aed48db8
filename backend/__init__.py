"""Web back end of iTaSC Studio (FastAPI + viser); filled in by the backend issue."""
