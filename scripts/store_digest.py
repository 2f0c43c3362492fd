#!/usr/bin/python3
"""Per-run digests of a Smart Taxi store, to check two stores hold the same results run for run.

    store_digest.py STORE GROUP                 one line per finished run: name, digest
    store_digest.py --compare A B GROUP [N]     exit 0 if both stores hold the same finished runs
                                                of GROUP (N of them, if given) with equal digests

A run's digest is a SHA-256 over its config (TOML), its summary without what differs from one
process to the next (timings, timestamps, the command line) and every episode row and trip row
of it (the compact chunks' bytes in a schema-2 store), floats written exactly (repr): equal digests mean bit-identical training. Only Python's
standard library (sqlite3, opened read-only).
"""
import hashlib
import json
import sqlite3
import sys

# summary.json keys that are not results: when and where the run happened, and how fast.
VOLATILE = {"command_line", "started_at", "finished_at", "train_seconds", "steps_per_second", "tool_version", "name"}


def digests(path, group):
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    out = {}
    tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    runs = db.execute(
        "SELECT id, name, config_toml, summary_json FROM runs WHERE group_name=? AND status='finished'", (group,)
    ).fetchall()
    for run_id, name, config, summary in runs:
        h = hashlib.sha256()
        h.update(config.encode())
        s = json.loads(summary)
        for k in VOLATILE:
            s.pop(k, None)
        h.update(json.dumps(s, sort_keys=True).encode())
        # Schema 2 keeps the rows in compact chunks (the same rows encode to the same bytes, in
        # chunks of a fixed size); a schema-1 store, or one not yet vacuumed, has row tables too.
        for table in ("episode_chunks", "trip_chunks"):
            if table in tables:
                for rows, data in db.execute(f"SELECT rows, data FROM {table} WHERE run_id=? ORDER BY chunk", (run_id,)):
                    h.update(repr(rows).encode())
                    h.update(data)
        for table, key in (("episodes", "episode"), ("trips", "trip")):
            if table in tables:
                for row in db.execute(f"SELECT * FROM {table} WHERE run_id=? ORDER BY {key}", (run_id,)):
                    h.update(repr(row[1:]).encode())
        out[name] = h.hexdigest()
    db.close()
    return out


def main(argv):
    if len(argv) >= 4 and argv[1] == "--compare":
        a, b, group = argv[2], argv[3], argv[4]
        want = int(argv[5]) if len(argv) > 5 else None
        da, db = digests(a, group), digests(b, group)
        only_a = sorted(set(da) - set(db))
        only_b = sorted(set(db) - set(da))
        differ = sorted(n for n in set(da) & set(db) if da[n] != db[n])
        ok = not only_a and not only_b and not differ and (want is None or len(da) == want)
        print(
            f"store_digest: group '{group}': {len(da)} finished runs in {a}, {len(db)} in {b}; "
            f"{len(set(da) & set(db)) - len(differ)} identical, {len(differ)} differ, "
            f"{len(only_a)} only in the first, {len(only_b)} only in the second"
            + (f" (expected {want})" if want is not None else "")
        )
        for n in (differ + only_a + only_b)[:10]:
            print(f"  {n}: {da.get(n, '-')[:16]} vs {db.get(n, '-')[:16]}")
        if ok:
            print(f"store_digest: identical, run for run (combined digest "
                  f"{hashlib.sha256(''.join(da[n] for n in sorted(da)).encode()).hexdigest()[:16]})")
        return 0 if ok else 1
    if len(argv) == 3:
        for name, d in sorted(digests(argv[1], argv[2]).items()):
            print(name, d)
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
