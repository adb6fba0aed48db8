"""Web back end of iTaSC Studio: FastAPI service, real-time session runner, viser mirror.

``itasc-studio serve`` starts it; :func:`backend.app.create_app` builds the ASGI app.
"""

from studio import __version__

__all__ = ["__version__"]
