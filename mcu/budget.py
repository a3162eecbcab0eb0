#!/usr/bin/env python3
"""Budgets of the Cortex-M4F build, proven from the build's own outputs.

  budget.py check  --nm NM --size SIZE --objects O... --mapper O... --images ELF...
                   [--link-map MAP --unlinked O...] [--budget-map MAP --beside O...]
      no allocator and no double-precision symbol in any object or linked
      image; the mapper's code as linked into the budget image (the
      mapper's API only, SM_NO_ISM: --budget-map) within TEXT_TARGET; the
      full library (--mapper objects summed) within TEXT_MAX; the features
      linked only if called (--beside) printed; and (with a link map) the
      objects left out of the mapper absent from the firmware.
  budget.py report --nm NM --objdump OBJDUMP --ci CI... --images ELF...
                   --sizes SIZES.O... --firmware ELF
      worst-case stack of the entry points (call graph from gcc's
      -fcallgraph-info=su files, library functions such as expf measured
      from the linked image's prologues), the workspace formula checked
      against sizeof in the cross build, and the firmware's flash and RAM.

Exit status 1 when a budget is broken; every number is printed either way.
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

ALLOCATORS = {"malloc", "calloc", "realloc", "free", "aligned_alloc",
              "posix_memalign", "_malloc_r", "_calloc_r", "_realloc_r", "_free_r"}
# ARM EABI double helpers (__aeabi_dadd, __aeabi_f2d, __aeabi_i2d, ...),
# libgcc's generic names, and the double versions of the C99 math we call.
DOUBLE_HELPER = re.compile(r"^(__aeabi_(d[a-z0-9]|cd|f2d|u?i2d|u?l2d)|"
                           r"__(add|sub|mul|div|neg)df3|__extendsfdf2|__truncdfsf2|"
                           r"__(fix|fixuns)dfsi|__float(un)?sidf)")
DOUBLE_MATH = {"exp", "log", "sqrt", "cos", "sin", "tan", "atan", "atan2", "floor",
               "ceil", "fmin", "fmax", "fabs", "pow", "fmod", "round", "trunc",
               "hypot", "ldexp", "frexp", "modf", "lround"}
# The budget is TEXT_TARGET. TEXT_MAX only catches growth of the full
# library (both models, the window), which no firmware need link whole:
# 10368 B reached with the host-call checks and shadow_free_logit, capped at
# the next 256 B step with 384 B to spare.
TEXT_MAX = 42 * 256       # the full library, every feature, summed (fail): 10368 B
TEXT_TARGET = 8 * 1024    # the mapper as linked in the budget image (fail; issue 13): 8126 B
STACK_MAX = 384           # update path (fail)
UPDATE_ROOT = "sm_mapper_update"
# newlib's cosf/sinf take this path only for |x| > 2^7 pi/2 (201 rad);
# sm_sensor_world_pose wraps every heading of an update into [-pi, pi]
# first (src/rig.c), and the cone adds at most pi/2 to it. Reported both
# with it (any angle, e.g. sm_cone_rasterize called with a raw pose) and
# without it (angles as the mapper passes them); the budget is the latter.
LONG_REDUCTION = ("__ieee754_rem_pio2f", "__kernel_rem_pio2f")
ROOTS = ["sm_mapper_update", "sm_mapper_update_subset", "sm_mapper_init",
         "sm_grid_follow", "sm_decoder_feed", "sm_frame_encode", "sm_fm_cone_ratio"]


def run(*cmd: str) -> str:
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def nm_names(nm: str, path: str, *flags: str) -> set[str]:
    return {line.split()[-1] for line in run(nm, *flags, path).splitlines() if line.strip()}


def berkeley_text(size: str, path: str) -> int:
    return int(run(size, path).splitlines()[1].split()[0])


# ---- check -------------------------------------------------------------

def check(a: argparse.Namespace) -> int:
    bad = []
    for obj in a.objects:
        undefined = nm_names(a.nm, obj, "-u")
        for name in sorted(undefined):
            if name in ALLOCATORS:
                bad.append(f"{obj}: references allocator {name}")
            if DOUBLE_HELPER.match(name) or name in DOUBLE_MATH:
                bad.append(f"{obj}: references double precision {name}")
    for elf in a.images:
        # Defined anywhere in the image = something pulled it in.
        for name in sorted(nm_names(a.nm, elf, "--defined-only")):
            if name in ALLOCATORS or DOUBLE_HELPER.match(name) or name in DOUBLE_MATH:
                bad.append(f"{elf}: links {name}")
    if a.budget_map:
        # The budget: the library bytes of an image that calls only the
        # mapper's API (mcu/mapper_image.c), as the linker kept them.
        linked = linked_bytes(Path(a.budget_map).read_text())
        text = sum(linked.values())
        print(f"mapper as linked ({a.budget_map}: the mapper's API only): {text} bytes "
              f"(budget {TEXT_TARGET})")
        print("  " + ", ".join(f"{k} {v}" for k, v in sorted(linked.items())))
        if text > TEXT_TARGET:
            bad.append(f"mapper code {text} bytes as linked exceeds the budget of {TEXT_TARGET}")
        for obj in a.beside:
            if linked.get(Path(obj).name):
                bad.append(f"the budget image links {linked[Path(obj).name]} bytes of "
                           f"{Path(obj).name}, a feature reported beside the budget")
    full = sum(berkeley_text(a.size, o) for o in a.mapper)
    print(f"full library (.text + .rodata of {len(a.mapper)} objects, every feature): {full} bytes "
          f"(regression cap {TEXT_MAX})")
    if full > TEXT_MAX:
        bad.append(f"library code {full} bytes exceeds its regression cap of {TEXT_MAX}")
    if a.beside:
        # Linked only by a firmware that calls them: reported, not budgeted.
        print("  linked only if called: " + ", ".join(
            f"{Path(o).name} {berkeley_text(a.size, o)}" for o in a.beside))
    if a.link_map:
        linked = linked_bytes(Path(a.link_map).read_text())
        print(f"  as linked into the firmware ({a.link_map}): {sum(linked.values())} bytes")
        for obj in a.unlinked:
            if linked.get(obj):
                bad.append(f"{obj} is left out of the mapper but the firmware links "
                           f"{linked[obj]} bytes of it")
    print(f"symbols: {len(a.objects)} objects and {len(a.images)} images free of "
          "malloc/calloc/realloc/free and double-precision helpers" if not bad else "")
    for b in bad:
        print("FAIL", b)
    return 1 if bad else 0


def linked_bytes(link_map: str) -> dict[str, int]:
    """.text and .rodata bytes each library object has in a linked image,
    from the linker's map (its memory map, after the discarded sections)."""
    out: dict[str, int] = {}
    body = link_map.split("Linker script and memory map", 1)[-1]
    for m in re.finditer(r"^ \.(?:text|rodata)\S*\s+0x[0-9a-f]+\s+0x([0-9a-f]+)\s+\S*libsonarmap\w*\.a\((\w+\.o)\)",
                         body, re.M):
        out[m.group(2)] = out.get(m.group(2), 0) + int(m.group(1), 16)
    return out


# ---- stack -------------------------------------------------------------

NODE = re.compile(r'node: \{ title: "([^"]+)" label: "([^"]*)"')
EDGE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
FRAME = re.compile(r"\\n(\d+) bytes \((static|dynamic|dynamic,bounded)\)")


def read_callgraphs(paths: list[str]):
    """Frames (bytes, kind) and callees of every function gcc compiled."""
    frames: dict[str, tuple[int, str]] = {}
    calls: dict[str, set[str]] = {}
    for p in paths:
        text = Path(p).read_text()
        for title, label in NODE.findall(text):
            m = FRAME.search(label)
            if m:
                frames[title] = (int(m.group(1)), m.group(2))
        for src, dst in EDGE.findall(text):
            calls.setdefault(src, set()).add(dst)
    return frames, calls


FUNC = re.compile(r"^[0-9a-f]+ <([^>]+)>:$")
INSN = re.compile(r"^\s+[0-9a-f]+:\s+(\S+)\s*(.*)$")


def regs_bytes(reglist: str) -> int:
    total = 0
    for part in reglist.strip("{} ").split(","):
        part = part.strip()
        m = re.match(r"([rsd])(\d+)-[rsd](\d+)", part)
        width = 8 if part.startswith("d") else 4
        total += (int(m.group(3)) - int(m.group(2)) + 1) * width if m else width
    return total


def read_image(objdump: str, elf: str):
    """Frames and callees of every function in a linked image, from its
    instructions: push/vpush/stmdb sp!/sub sp. Summed over the whole
    function, so a shrink-wrapped function is over-counted, never under."""
    frames: dict[str, tuple[int, str]] = {}
    calls: dict[str, set[str]] = {}
    fn = None
    for line in run(objdump, "-d", "--no-show-raw-insn", elf).splitlines():
        m = FUNC.match(line)
        if m:
            fn = m.group(1)
            frames[fn] = (0, "static")
            calls[fn] = set()
            continue
        m = INSN.match(line)
        if not m or fn is None:
            continue
        op, args = m.group(1), m.group(2).split("\t@")[0].split(" @ ")[0].strip()
        n = 0
        if op.startswith(("push", "vpush")):
            n = regs_bytes(args)
        elif op.startswith("stmdb") and args.startswith("sp!"):
            n = regs_bytes(args.split(",", 1)[1])
        elif re.match(r"subw?(\.w)?$", op) and re.match(r"sp, (sp, )?#\d+", args):
            n = int(args.rsplit("#", 1)[1])
        elif op.startswith("str") and "[sp, #-" in args and args.endswith("]!"):
            n = int(re.search(r"#-(\d+)", args).group(1))
        elif op.startswith(("bl", "b.", "b ")) or op in ("b", "bl"):
            t = re.search(r"<([^>+]+)>", args)
            if op.startswith("blx") and not t:
                calls[fn].add("<indirect>")
            elif t and t.group(1) != fn:
                calls[fn].add(t.group(1))
        elif op.startswith("blx"):
            calls[fn].add("<indirect>")
        frames[fn] = (frames[fn][0] + n, "static")
    return frames, calls


def worst_path(root: str, frames, calls, image_frames, image_calls, seen=()):
    """(bytes, path, notes) of the deepest chain of calls below root."""
    if root in seen:
        return 0, [root + " (recursion!)"], {"recursion"}
    if root in frames:
        own, kind = frames[root]
        callees = calls.get(root, set())
        notes = {"dynamic"} if kind != "static" else set()
    elif root in image_frames:
        own, callees, notes = image_frames[root][0], image_calls.get(root, set()), set()
    elif root in ("__indirect_call", "<indirect>"):
        return 0, ["<callback>"], {"indirect"}
    else:
        return 0, [root + " (?)"], {"unknown"}
    best, best_path = 0, []
    for c in sorted(callees):
        # gcc names static functions "file:name"; the image knows "name".
        b, p, n = worst_path(c, frames, calls, image_frames, image_calls, seen + (root,))
        notes |= n
        if b > best:
            best, best_path = b, p
    name = root.split(":")[-1]
    return own + best, [f"{name}({own})"] + best_path, notes


def symbol_sizes(nm: str, obj: str) -> dict[str, int]:
    out = {}
    for line in run(nm, "-S", obj).splitlines():
        parts = line.split()
        if len(parts) == 4:
            out[parts[3]] = int(parts[1], 16)
    return out


def workspace_formula(c: int, b: int, s: int) -> int:
    # cell, dist, bearing, p_hit, logit, grad, and the sort's 4 staging
    # arrays (which the forward model's r and 1 - r share): 10 arrays of
    # 4-byte values; bin_count: uint16[B + 1], padded to 4; sensor_pose:
    # 3 floats a sensor; n_cells: 4 (src/sm_internal.h, sm_ws).
    return 40 * c + (2 * (b + 1) + 3) // 4 * 4 + 12 * s + 4


def report(a: argparse.Namespace) -> int:
    bad = []
    frames, calls = read_callgraphs(a.ci)
    image_frames, image_calls = {}, {}
    for elf in reversed(a.images):
        f, c = read_image(a.objdump, elf)
        image_frames.update(f)
        image_calls.update(c)
    print("worst-case stack (bytes; gcc -fstack-usage frames along the deepest call chain,")
    print("  newlib functions measured from the linked image):")
    wrapped_calls = {k: v - {LONG_REDUCTION[1]} if k == LONG_REDUCTION[0] else v
                     for k, v in image_calls.items()}
    print(f"  {'entry point':24s} {'wrapped':>7s} {'any angle':>9s}  deepest chain (wrapped angles)")
    for root in ROOTS:
        total, path, notes = worst_path(root, frames, calls, image_frames, wrapped_calls)
        raw, _, _ = worst_path(root, frames, calls, image_frames, image_calls)
        extra = " + your callback" if "indirect" in notes else ""
        print(f"  {root:24s} {total:7d} {raw:9d}  {' > '.join(path)}{extra}")
        for n in sorted(notes - {"indirect"}):
            bad.append(f"{root}: {n} stack use in the call graph")
        if root == UPDATE_ROOT:
            update = total
    print(f"  update path (sm_mapper_update): {update} bytes (budget {STACK_MAX})")
    if update > STACK_MAX:
        bad.append(f"update path needs {update} bytes of stack > {STACK_MAX}")
    if a.ci_budget:
        # The budget image's library (SM_NO_ISM) has its own call graphs.
        f, c = read_callgraphs(a.ci_budget)
        lean, path, _ = worst_path(UPDATE_ROOT, f, c, image_frames, wrapped_calls)
        print(f"  the same in the budget image's build: {lean} bytes ({' > '.join(path)})")
        if lean > STACK_MAX:
            bad.append(f"budget image: update path needs {lean} bytes of stack > {STACK_MAX}")
    print("\nworkspace (caller-owned scratch, one per mapper):")
    print("  sizeof(sm_workspace) = 40*SM_MAX_CONE_CELLS + 2*(SM_MAX_DIST_BINS + 1) "
          "rounded up to 4 + 12*SM_MAX_SENSORS + 4 bytes")
    for obj in a.sizes:
        sz = symbol_sizes(a.nm, obj)
        c, b, s = (sz["sm_value_max_cone_cells"], sz["sm_value_max_dist_bins"],
                   sz["sm_value_max_sensors"])
        want, got = workspace_formula(c, b, s), sz["sm_sizeof_workspace"]
        layout = sz["sm_sizeof_workspace_layout"]
        same = want == got == layout
        print(f"  SM_MAX_CONE_CELLS={c} SM_MAX_DIST_BINS={b} SM_MAX_SENSORS={s}: "
              f"formula {want}, sizeof {got} ({got / 1024:.1f} KiB), private layout {layout}"
              f"{'' if same else '  MISMATCH'}")
        if not same:
            bad.append(f"workspace formula {want}, sizeof {got}, layout {layout} differ ({obj})")
        print(f"    sm_mapper {sz['sm_sizeof_mapper']}, sm_decoder {sz['sm_sizeof_decoder']}, "
              f"sm_frame {sz['sm_sizeof_frame']}, sm_rig {sz['sm_sizeof_rig']} bytes")
    if a.firmware:
        text, data, bss = (int(v) for v in run(a.size, a.firmware).splitlines()[1].split()[:3])
        syms = {}
        for line in run(a.nm, a.firmware).splitlines():
            parts = line.split()
            if len(parts) == 3:
                syms[parts[2]] = int(parts[0], 16)
        stack = syms["__stack_top__"] - syms["__bss_end__"]
        print(f"\nfirmware example ({a.firmware}):")
        print(f"  flash {text + data} bytes (code and constants {text}, .data image {data})")
        print(f"  RAM   {data + bss} bytes static (.data {data}, .bss {bss}: map, workspace, "
              f"mapper, decoder) + {stack} bytes of stack reserved")
    for b in bad:
        print("FAIL", b)
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["check", "report"])
    ap.add_argument("--nm", default="arm-none-eabi-nm")
    ap.add_argument("--size", default="arm-none-eabi-size")
    ap.add_argument("--objdump", default="arm-none-eabi-objdump")
    ap.add_argument("--objects", nargs="*", default=[])
    ap.add_argument("--mapper", nargs="*", default=[])
    ap.add_argument("--images", nargs="*", default=[])
    ap.add_argument("--ci", nargs="*", default=[])
    ap.add_argument("--ci-budget", nargs="*", default=[])
    ap.add_argument("--sizes", nargs="*", default=[])
    ap.add_argument("--firmware")
    ap.add_argument("--link-map")
    ap.add_argument("--unlinked", nargs="*", default=[])
    ap.add_argument("--budget-map")
    ap.add_argument("--beside", nargs="*", default=[])
    a = ap.parse_args()
    return check(a) if a.mode == "check" else report(a)


if __name__ == "__main__":
    sys.exit(main())
