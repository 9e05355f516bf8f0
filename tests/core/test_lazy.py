"""The packages' lazy re-exports: importing a package loads no torch; each name resolves to its module's."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

PACKAGES = ("tactilecli.evaluate", "tactilecli.models", "tactilecli.train", "tactilecli.policy", "tactilecli.policy.act")


def test_importing_the_packages_loads_no_torch() -> None:
    code = f"import sys; import {', '.join(PACKAGES)}; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.mark.parametrize("package", PACKAGES)
def test_every_exported_name_resolves_and_an_unknown_one_is_attribute_error(package: str) -> None:
    pkg = importlib.import_module(package)
    assert pkg.__all__ == sorted(pkg._EXPORTS)
    for name, module in pkg._EXPORTS.items():
        assert getattr(pkg, name) is getattr(importlib.import_module(module), name)
    with pytest.raises(AttributeError, match=rf"module '{package}' has no attribute 'no_such_name'"):
        pkg.no_such_name  # noqa: B018
