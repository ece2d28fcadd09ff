"""``python -m app.openapi_dump > openapi.yaml``: the app's schema, as checked in."""

from __future__ import annotations

import sys

import yaml

from .main import create_app
from .settings import Settings


def openapi_document() -> dict:
    # Defaults only: the schema must not depend on the environment it is generated in.
    return create_app(Settings.model_construct()).openapi()


def main() -> None:
    sys.stdout.write(yaml.safe_dump(openapi_document(), sort_keys=False, allow_unicode=True, width=100))


if __name__ == "__main__":
    main()
