#!/usr/bin/env python3
"""Every flag a message suggests exists (docs/reliability.md).

Scans the string literals of libs/, apps/ and pipelines/ (not the benchmark
tools under libs/*/bench, which have flags of their own) for command-line
flags (--name) and checks each against the --help of the executables in
BIN_DIR: a flag that follows an executable's name in the same clause
("run carf_sfm --images DIR") must be one of that executable's flags; any
other must be a flag that some executable has. Flags of the COLMAP binary (--image_path: with an
underscore) are not ours and are skipped, and so are the options that
pipelines/src/slurm_*.cc passes to Slurm's clients (sbatch, squeue). Prints each offender with its
file and line; exit 1 when there is one.

  check_flag_messages.py BIN_DIR SOURCE_DIR
"""
import os
import re
import subprocess
import sys

bin_dir, root = sys.argv[1], sys.argv[2]
executables = sorted(d for d in os.listdir(os.path.join(root, "apps")) if d.startswith("carf_"))
flag_re = re.compile(r"(?<![\w-])--[a-z][a-z0-9_-]*")
helps = {}
for exe in executables:
    path = os.path.join(bin_dir, exe)
    if not os.path.exists(path):
        sys.exit(f"check_flag_messages: {path} not built")
    out = subprocess.run([path, "--help"], capture_output=True, text=True).stdout
    helps[exe] = set(flag_re.findall(out)) | {"--help"}
every = set().union(*helps.values())

literal_re = re.compile(r'"((?:[^"\\\n]|\\.)*)"')
definition_re = re.compile(r"add_(option|flag|subcommand)\s*\(")
# Options of Slurm's clients, passed (not suggested) by the Slurm executor.
slurm_flags = {"--parsable", "--states", "--job-name", "--output", "--chdir", "--kill-on-invalid-dep",
               "--dependency", "--gres", "--cpus-per-task", "--time"}
offenders, checked = [], 0
for top in ("libs", "apps", "pipelines"):
    for dirpath, _, files in os.walk(os.path.join(root, top)):
        if "/bench" in dirpath:
            continue
        for name in files:
            if not name.endswith((".cc", ".h", ".cu")):
                continue
            path = os.path.join(dirpath, name)
            for number, line in enumerate(open(path, encoding="utf-8", errors="replace"), 1):
                if definition_re.search(line) or line.lstrip().startswith("//"):
                    continue  # a flag's own definition; a comment
                for literal in literal_re.findall(line):
                    for m in flag_re.finditer(literal):
                        flag = m.group(0)
                        if "_" in flag:
                            continue  # COLMAP's own flags
                        if name.startswith("slurm_") and flag in slurm_flags:
                            continue
                        checked += 1
                        # The executable this clause is about: the last one named before
                        # the flag with no clause break (, ; or) between them.
                        before = literal[: m.start()]
                        clause = re.split(r"[,;(]| or ", before)[-1]
                        named = [e for e in executables if re.search(rf"\b{e}\b", clause)]
                        if named:
                            ok = flag in helps[named[-1]]
                            where = named[-1]
                        else:
                            ok = flag in every
                            where = "any executable"
                        if not ok:
                            offenders.append(f"{os.path.relpath(path, root)}:{number}: {flag} is not a flag of {where}")
for o in offenders:
    print(o)
print(f"check_flag_messages: {checked} flags in messages checked against {len(executables)} executables, "
      f"{len(offenders)} unknown")
sys.exit(1 if offenders else 0)
