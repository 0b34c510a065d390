"""ThinkBot service: ``create_app(settings)`` builds the FastAPI app (run it with
``thinkbot serve``)."""

from thinkbot.service.app import create_app
from thinkbot.service.settings import Limits, Settings

__all__ = ["Limits", "Settings", "create_app"]
