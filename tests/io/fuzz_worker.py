"""Child process of ``test_fuzz.py``: read the files named on stdin, one result per line.

Run as ``python fuzz_worker.py`` with the address-space limit already set by
the parent. Each input line is a path; each output line is a JSON object:
``{"ok": true, "names": [...], "n": n_samples}`` for a file that reads,
``{"ok": false, "sysid": bool, "type": ..., "msg": ...}`` for one that raises.
"""

from __future__ import annotations

import json
import sys
import traceback


def main() -> None:
    import sysid
    from sysid.errors import SysidError
    from sysid.io import mat

    # the reader's own bound on HDF5 reads must fire before the parent's 10 s limit
    mat.V73_TIMEOUT_S = 4.0

    print(json.dumps({"ready": True}), flush=True)
    for line in sys.stdin:
        path = line.rstrip("\n")
        try:
            rec = sysid.read(path)
            out = {"ok": True, "names": list(rec.names), "n": int(rec.n_samples)}
        except SysidError as e:
            out = {"ok": False, "sysid": True, "type": type(e).__name__, "msg": str(e)}
        except BaseException as e:  # noqa: BLE001 - reported to the parent, which fails the case
            tb = traceback.format_exception(type(e), e, e.__traceback__)
            out = {"ok": False, "sysid": False, "type": type(e).__name__,
                   "msg": "".join(tb[-3:])[-1500:]}
        print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
