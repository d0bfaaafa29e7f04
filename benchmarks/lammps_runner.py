"""Run LAMMPS' ``gran/hooke/history`` on a benchmark state and read its throughput.

Writes the state as a LAMMPS data file (``atom_style sphere``), runs ``benchmarks/lammps/in.bench`` with the
LAMMPS executable (``lmp`` from Debian's ``lammps`` package, or ``$LAMMPS_EXE``), optionally under ``mpirun -np P``,
and parses the timed run's ``Loop time of X on P procs for S steps with N atoms`` line.

Masses: LAMMPS' ``read_data`` turns the density column into a mass with the **sphere** volume pi D^3 / 6, also
when ``dimension 2`` (``AtomVecSphere::data_atom_post``), so the data file carries density = 6 / (pi D) to give
mass = D^2; the deck prints the total mass and :func:`run_lammps` checks it against sum(D^2).
``fix nve/sphere disc`` then uses the disc moment of inertia m r^2 / 2.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

DECK = Path(__file__).resolve().parent / "lammps" / "in.bench"

_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")
_CPU = re.compile(r"([0-9.]+)% CPU use with (\d+) MPI tasks")
_BUILDS = re.compile(r"Neighbor list builds = (\d+)")
_MASS = re.compile(r"BENCH_MASS_TOTAL ([0-9.eE+-]+)")

__all__ = ["find_lammps", "write_data_file", "run_lammps"]


def find_lammps() -> str | None:
    """Path of the LAMMPS executable: ``$LAMMPS_EXE``, else ``lmp``, ``lmp_serial`` or ``lmp_mpi`` on PATH."""
    exe = os.environ.get("LAMMPS_EXE")
    if exe:
        return shutil.which(exe) or (exe if os.path.exists(exe) else None)
    for name in ("lmp", "lmp_serial", "lmp_mpi"):
        path = shutil.which(name)
        if path:
            return path
    return None


def write_data_file(path: Path, positions: np.ndarray, radii: np.ndarray, box: np.ndarray) -> None:
    """Write a 2D ``atom_style sphere`` data file (atomically): id type diameter density x y z.

    Parameters
    ----------
    positions : ndarray, shape (N, 2)
        Centres in [0, Lx) x [0, Ly) (length units).
    radii : ndarray, shape (N,)
        Radii (length units); diameters D = 2 r are written, with density 6 / (pi D) so that mass = D^2.
    box : ndarray, shape (2,)
        (Lx, Ly).
    """
    path = Path(path)
    d = 2.0 * np.asarray(radii, dtype=np.float64)
    rho = 6.0 / (np.pi * d)
    n = d.size
    lines = [
        "LAMMPS data file: quadrons DEM throughput benchmark state (mass = D^2)",
        "",
        f"{n} atoms",
        "1 atom types",
        "",
        f"0.0 {box[0]:.17g} xlo xhi",
        f"0.0 {box[1]:.17g} ylo yhi",
        "-0.5 0.5 zlo zhi",
        "",
        "Atoms # sphere",
        "",
    ]
    body = "\n".join(
        f"{k + 1} 1 {d[k]:.17g} {rho[k]:.17g} {positions[k, 0]:.17g} {positions[k, 1]:.17g} 0.0" for k in range(n)
    )
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write("\n".join(lines) + "\n" + body + "\n")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def run_lammps(
    positions: np.ndarray,
    radii: np.ndarray,
    box: np.ndarray,
    dt: float,
    steps: int,
    warmup: int,
    ranks: int = 1,
    skin: float = 0.3,
    workdir: Path | None = None,
    exe: str | None = None,
) -> dict:
    """Run the deck on one state and return its throughput.

    Returns
    -------
    dict
        ``disc_steps_per_s`` (N * steps / loop time), ``wall_s`` (LAMMPS' loop time of the timed run, s),
        ``steps``, ``n_grains``, ``ranks``, ``engine``, ``version`` (LAMMPS' banner line), ``cpu_use_pct``
        (LAMMPS' "% CPU use" of the timed run: CPU time / loop time, per rank; below 100 when other processes
        share the cores) and ``disc_steps_per_cpu_s`` (throughput per CPU second of one rank: on a shared
        machine, the better estimate of the uncontended figure), ``contacts_per_disc`` (at the last step) and
        ``rebuilds`` (neighbour-list builds during the timed run).
    """
    exe = exe or find_lammps()
    if exe is None:
        raise RuntimeError("LAMMPS not found (install Debian's 'lammps' package or set LAMMPS_EXE)")
    workdir = Path(workdir) if workdir is not None else Path(tempfile.mkdtemp(prefix="lammps_bench_"))
    workdir.mkdir(parents=True, exist_ok=True)
    data = workdir / f"state_N{radii.size}.data"
    write_data_file(data, positions, radii, box)
    cmd = [exe, "-in", str(DECK), "-log", str(workdir / "log.lammps")]
    for name, value in (("datafile", data), ("dt", repr(float(dt))), ("nwarm", int(warmup)),
                        ("nsteps", int(steps)), ("skin", repr(float(skin)))):
        cmd += ["-var", name, str(value)]
    if ranks > 1:
        mpirun = shutil.which("mpirun")
        if mpirun is None:
            raise RuntimeError("mpirun not found; cannot run LAMMPS on more than one rank")
        cmd = [mpirun, "--allow-run-as-root", "--oversubscribe", "-np", str(int(ranks))] + cmd
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True, env=env)
    out = proc.stdout + proc.stderr
    if proc.returncode != 0:
        tail = "\n".join(out.strip().splitlines()[-15:])
        raise RuntimeError(f"LAMMPS failed (exit {proc.returncode}):\n{tail}")
    loops = _LOOP.findall(out)
    if not loops:
        raise RuntimeError("no 'Loop time' line in LAMMPS output")
    loop_s, procs, nsteps, natoms = float(loops[-1][0]), int(loops[-1][1]), int(loops[-1][2]), int(loops[-1][3])
    mass = _MASS.search(out)
    want = float(np.sum((2.0 * radii) ** 2))
    if mass is None or abs(float(mass.group(1)) / want - 1.0) > 1e-9:
        got = mass.group(1) if mass else "nothing"
        raise RuntimeError(f"LAMMPS total mass is {got}, expected sum(D^2) = {want:.15g}")
    builds = _BUILDS.findall(out)
    thermo = re.findall(r"^\s*(\d+)\s+(\d+)\s+([0-9.eE+-]+)\s+([0-9.eE+-]+)\s*$", out, flags=re.M)
    cpu = _CPU.findall(out)
    cpu_pct = float(cpu[-1][0]) if cpu else None
    version = next((ln.strip() for ln in out.splitlines() if ln.startswith("LAMMPS (")), "LAMMPS")
    return {
        "engine": "lammps gran/hooke/history",
        "version": version,
        "n_grains": natoms,
        "steps": nsteps,
        "wall_s": loop_s,
        "ranks": procs,
        "disc_steps_per_s": natoms * nsteps / loop_s,
        "cpu_use_pct": cpu_pct,
        "contacts_per_disc": float(thermo[-1][3]) if thermo else None,
        "rebuilds": int(builds[-1]) if builds else -1,
        "disc_steps_per_cpu_s": natoms * nsteps / (loop_s * cpu_pct / 100.0) if cpu_pct else None,
    }
