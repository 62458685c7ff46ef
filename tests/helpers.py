"""Small helpers several test modules share (not fixtures)."""

import os


def descendants(pid: int) -> list[int]:
    """Every process below pid (children, their children...), from /proc."""
    kids, found = {pid}, []
    changed = True
    while changed:
        changed = False
        for d in os.listdir("/proc"):
            if not d.isdigit():
                continue
            try:
                ppid = int(open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            if ppid in kids and int(d) not in kids:
                kids.add(int(d))
                found.append(int(d))
                changed = True
    return found
