"""Everything that touches a bus or a file: CAN, codec, emulated rig I/O, records, config files."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from collections.abc import Sequence
from types import ModuleType

__all__ = ["mf4"]


class _AsammdfOnDemand(importlib.abc.MetaPathFinder):
    """`import can` imports asammdf, and pandas with it, for python-can's MF4 reader and writer: 0.65 s of
    the 0.8 s a bench or a BCU process took to start here, and minutes under a software-emulated guest.
    Until mf4() asks for it, `import asammdf` fails as on a machine without the optional extra, and
    python-can imports without it."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None = None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname == "asammdf" or fullname.startswith("asammdf."):
            raise ModuleNotFoundError("asammdf is imported on demand (hil.io.mf4())", name=fullname)
        return None


_ON_DEMAND = _AsammdfOnDemand()
if "can" not in sys.modules and "asammdf" not in sys.modules:
    sys.meta_path.insert(0, _ON_DEMAND)


def mf4() -> bool:
    """python-can's MF4 support with asammdf, imported now; False where asammdf is not installed."""
    if _ON_DEMAND in sys.meta_path:
        sys.meta_path.remove(_ON_DEMAND)
    if importlib.util.find_spec("asammdf") is None:
        return False
    import can
    import can.io.mf4

    if can.io.mf4.asammdf is None:  # imported while asammdf was held back: again, with it
        importlib.reload(can.io.mf4)
        can.MF4Reader = can.io.mf4.MF4Reader  # type: ignore[misc]
        can.MF4Writer = can.io.mf4.MF4Writer  # type: ignore[misc]
    return True
