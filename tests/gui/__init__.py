"""The real-window tier (a package, so its conftest is ``gui.conftest`` and never shadows ``tests/conftest``)."""
