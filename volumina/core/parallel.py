"""Running independent pieces of an array computation on every core: NumPy releases the
GIL inside its loops, so threads over disjoint chunks (slabs, blocks, batches of lines or
contours) use the machine's cores without copying data between processes."""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor


def on_every_core(fn, items) -> list:
    """[fn(item) for item in items], the items spread over a thread per core. Each call must
    write only its own part of any shared output."""
    items = list(items)
    if len(items) <= 1:
        return [fn(i) for i in items]
    with ThreadPoolExecutor(max_workers=min(len(items), os.cpu_count() or 1)) as pool:
        return list(pool.map(fn, items))
