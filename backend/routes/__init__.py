"""The REST routers of the API, one module per resource family."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from backend.session import Session


def get_session(request: Request) -> Session:
    """The session the app serves."""
    session: Session = request.app.state.session
    return session


SessionDep = Annotated[Session, Depends(get_session)]
