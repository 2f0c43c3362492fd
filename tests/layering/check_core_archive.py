#!/usr/bin/python3
"""The core library links no SQLite, zlib, JSON, TOML, libtorch or plotting code, and is position-independent.

  check_core_archive.py symbols ARCHIVE NM
      nm: the archive defines and references no sqlite3_* symbol, no zlib symbol (crc32, adler32,
      inflate*, deflate*, gz*, ...), nothing of nlohmann, toml or libtorch (demangled), and its bytes hold
      no "gnuplot" (the plots call gnuplot by name).
  check_core_archive.py pic ARCHIVE CXX OUT_DIR FMT_LIBRARY [FLAGS...]
      the whole archive linked into a shared library (-Wl,--whole-archive) succeeds, which needs
      position-independent code; with -Wl,--no-undefined and only fmt and the thread library
      beside it (not under the sanitizers, whose runtime a shared library leaves undefined), so
      the core needs nothing else.
"""
import os
import re
import subprocess
import sys

ZLIB = re.compile(r"^(crc32(_z|_combine\w*)?|adler32\w*|inflate\w*|deflate\w*|compress2?|compressBound|"
                  r"uncompress2?|zlibVersion|zlibCompileFlags|zError|gz\w+|get_crc_table|z_errmsg)$")


def nm(tool, archive, *flags):
    out = subprocess.run([tool, "-P", *flags, archive], check=True, capture_output=True, text=True).stdout
    symbols = []
    for line in out.splitlines():
        parts = line.split()
        # "name type [value size]"; member headers ("lib.a[x.o]:") have no type letter.
        if len(parts) >= 2 and len(parts[1]) == 1 and not parts[0].endswith(":"):
            symbols.append((parts[0], parts[1]))
    return symbols


def check_symbols(archive, tool):
    raw = nm(tool, archive)
    demangled = nm(tool, archive, "-C")
    if not raw:
        return [f"{archive}: nm listed no symbols"]
    found = {}  # what -> the symbols

    def hit(what, name):
        found.setdefault(what, []).append(name)

    for name, _ in raw:
        if name.startswith("sqlite3"):
            hit("SQLite", name)
        if ZLIB.match(name):
            hit("zlib", name)
        if "nlohmann" in name:
            hit("nlohmann-json", name)
    for name, _ in demangled:
        if name.startswith("toml::") or "toml::v" in name or "(toml::" in name or "<toml::" in name:
            hit("tomlplusplus", name)
        # libtorch (the deep agents' library links it, the core must not).
        if re.match(r"^(at|c10|torch|caffe2)::", name) or re.search(r"[(<, ](at|c10|torch)::", name):
            hit("libtorch", name)
    errors = [f"{archive} defines or references {len(set(v))} {what} symbols, e.g. {sorted(set(v))[0][:120]}"
              for what, v in sorted(found.items())]
    with open(archive, "rb") as f:
        if b"gnuplot" in f.read():
            errors.append(f"{archive} holds the string \"gnuplot\" (plotting code)")
    if not any("smarttaxi::TaxiEnv" in n for n, k in demangled if k != "U"):
        errors.append(f"{archive} defines no smarttaxi::TaxiEnv: not the core library?")
    return errors


def check_pic(archive, cxx, out_dir, fmt_library, flags):
    os.makedirs(out_dir, exist_ok=True)
    out = os.path.join(out_dir, "libsmarttaxi_core_pic_check.so")
    sanitized = any("-fsanitize" in f for f in flags)
    cmd = [cxx, *flags, "-shared", "-o", out, "-Wl,--whole-archive", archive, "-Wl,--no-whole-archive", fmt_library,
           "-pthread"]
    if not sanitized:
        cmd.append("-Wl,--no-undefined")
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        return ["linking the core into a shared library failed (not PIC, or it needs more than fmt and threads):",
                " ".join(cmd), r.stdout + r.stderr]
    print(" ".join(cmd))
    return []


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "symbols":
        errs = check_symbols(sys.argv[2], sys.argv[3])
    elif len(sys.argv) >= 6 and sys.argv[1] == "pic":
        errs = check_pic(sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5], [f for a in sys.argv[6:] for f in a.split()])
    else:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    for e in errs:
        print(e)
    if not errs:
        print(f"ok: {sys.argv[1]} {sys.argv[2]}")
    sys.exit(1 if errs else 0)
