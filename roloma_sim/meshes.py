"""Visual meshes for MuJoCo: the URDF's Collada (.dae) files converted to Wavefront OBJ, cached.

MuJoCo cannot read Collada. Each `.dae` referenced by a `<visual>` of the URDF is converted once with
the `assimp` command-line tool shipped by the `cmeel-assimp` wheel (a Pinocchio dependency) and cached in
`roloma_planner.config.cache_dir() / "meshes"`, keyed by the source path, its mtime and size, the converter
version and the face budget. Later calls only read a small JSON manifest.

Conversion steps (all lengths in metres, coordinates in the URDF *mesh* frame, i.e. the frame of the
`<visual><origin>`):
1. `assimp export src.dae out.obj` (assimp turns the files' Z_UP into Y-up: the vertices are rotated back by
   +90 deg about x, (x, y, z) -> (x, -z, y); checked against coal's own loader and visually);
2. faces are grouped by material; each group becomes one OBJ "part" with one RGBA colour (the material's
   diffuse colour; textured materials get the mean colour of their texture image);
3. meshes above `max_faces` are decimated by vertex clustering on a uniform grid (good enough for
   pictures; the meshes never take part in dynamics or contacts).

A mesh that cannot be converted is skipped with a `RuntimeWarning` (that link then has no visual mesh);
conversion errors never propagate out of `ensure_meshes` / `ensure_mesh_assets`.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from roloma_planner.config import cache_dir

CONVERTER_VERSION = 3          # bump to invalidate every cached conversion

# Rotation taking assimp's Y-up output back to the file's Z-up frame: +90 deg about x.
_Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0],
                          [0.0, 0.0, -1.0],
                          [0.0, 1.0, 0.0]])


class MeshConversionError(RuntimeError):
    """A mesh file could not be converted (missing file, assimp failure, empty result)."""


@dataclass(frozen=True)
class MeshPart:
    """One single-colour piece of a converted mesh: an OBJ file and its RGBA colour (0..1)."""

    path: Path
    rgba: tuple[float, float, float, float]
    faces: int


@dataclass(frozen=True)
class MeshAsset:
    """A converted mesh. `path` is the merged OBJ (all parts), `parts` the per-material pieces.

    `bounds` is the (2, 3) axis-aligned bounding box [min; max] of the full-resolution mesh in the URDF
    mesh frame [m].
    """

    source: Path
    path: Path
    parts: tuple[MeshPart, ...]
    bounds: np.ndarray
    faces: int
    faces_source: int


# ---- locating files -------------------------------------------------------------------------------
def _site_packages() -> list[Path]:
    import site

    paths = [Path(sysconfig.get_paths()["purelib"])]
    try:
        paths += [Path(p) for p in site.getsitepackages()]
    except AttributeError:  # pragma: no cover - virtualenv without getsitepackages
        pass
    return paths


def cmeel_prefix() -> Path:
    """`<site-packages>/cmeel.prefix` (holds the assimp binary and example-robot-data)."""
    for sp in _site_packages():
        p = sp / "cmeel.prefix"
        if p.is_dir():
            return p
    raise FileNotFoundError("no cmeel.prefix directory in site-packages (is the `pin` wheel installed?)")


def assimp_executable() -> Path:
    """Path of the `assimp` command-line tool from the cmeel-assimp wheel."""
    exe = cmeel_prefix() / "bin" / "assimp"
    if exe.is_file():
        return exe
    found = shutil.which("assimp")
    if found:
        return Path(found)
    raise FileNotFoundError(f"assimp binary not found at {exe} nor on PATH")


def resolve_mesh_uri(uri: str, urdf_path: Path | None = None) -> Path:
    """Resolve a URDF mesh filename (`package://pkg/rel`, `file://`, absolute or URDF-relative) to a path.

    `package://<pkg>/...` is looked up as `<site-packages>/cmeel.prefix/share/<pkg>/...`.
    Raises FileNotFoundError if it does not exist.
    """
    if uri.startswith("package://"):
        rest = uri[len("package://"):]
        pkg, _, rel = rest.partition("/")
        candidates = [sp / "cmeel.prefix" / "share" / pkg / rel for sp in _site_packages()]
        if urdf_path is not None:  # a ROS-style layout next to the URDF: .../<pkg>/robots/x.urdf
            for parent in Path(urdf_path).resolve().parents:
                if parent.name == pkg:
                    candidates.append(parent / rel)
    elif uri.startswith("file://"):
        candidates = [Path(uri[len("file://"):])]
    else:
        p = Path(uri)
        candidates = [p if p.is_absolute() or urdf_path is None else Path(urdf_path).parent / p]
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise FileNotFoundError(f"mesh '{uri}' not found; tried {[str(c) for c in candidates]}")


def urdf_visual_mesh_filenames(urdf_path: Path) -> list[str]:
    """The distinct `<visual>` mesh filenames of a URDF, in order of appearance."""
    root = ET.parse(str(urdf_path)).getroot()
    names: list[str] = []
    for vis in root.iter("visual"):
        mesh = vis.find("geometry/mesh")
        if mesh is not None and mesh.get("filename") and mesh.get("filename") not in names:
            names.append(mesh.get("filename"))
    return names


# ---- OBJ / MTL io -----------------------------------------------------------------------------------
def _read_mtl(path: Path, texture_dir: Path) -> dict[str, tuple[float, float, float, float]]:
    """Material name -> RGBA from an assimp MTL file (textures -> mean texture colour)."""
    colours: dict[str, tuple[float, float, float, float]] = {}
    if not path.is_file():
        return colours
    name, kd, alpha, tex = None, (0.6, 0.6, 0.6), 1.0, None

    def flush():
        if name is None:
            return
        rgb = kd
        if tex is not None:
            rgb = _texture_mean(texture_dir / Path(tex).name) or (0.25, 0.25, 0.25)
        colours[name] = (float(rgb[0]), float(rgb[1]), float(rgb[2]), float(alpha))

    for line in path.read_text(errors="replace").splitlines():
        tok = line.split()
        if not tok:
            continue
        if tok[0] == "newmtl":
            flush()
            name, kd, alpha, tex = " ".join(tok[1:]), (0.6, 0.6, 0.6), 1.0, None
        elif tok[0] == "Kd" and len(tok) >= 4:
            kd = tuple(float(x) for x in tok[1:4])
        elif tok[0] == "d" and len(tok) >= 2:
            alpha = float(tok[1])
        elif tok[0] == "map_Kd" and len(tok) >= 2:
            tex = tok[-1]
    flush()
    return colours


def _texture_mean(path: Path) -> tuple[float, float, float] | None:
    try:
        import imageio.v3 as iio

        img = np.asarray(iio.imread(path), dtype=float)
        if img.ndim == 2:
            img = img[..., None].repeat(3, axis=-1)
        rgb = img.reshape(-1, img.shape[-1])[:, :3].mean(axis=0) / 255.0
        return float(rgb[0]), float(rgb[1]), float(rgb[2])
    except Exception:
        return None


def _read_obj(path: Path) -> tuple[np.ndarray, list[tuple[str, np.ndarray]]]:
    """Vertices (n, 3) and [(material, faces (m, 3) 0-based)] of an OBJ file (polygons fan-triangulated)."""
    verts: list[list[float]] = []
    groups: dict[str, list[list[int]]] = {}
    current = groups.setdefault("", [])
    with open(path, errors="replace") as f:
        for line in f:
            if line.startswith("v "):
                p = line.split()
                verts.append([float(p[1]), float(p[2]), float(p[3])])
            elif line.startswith("f "):
                idx = []
                for t in line.split()[1:]:
                    i = int(t.split("/")[0])
                    idx.append(i - 1 if i > 0 else len(verts) + i)
                for k in range(1, len(idx) - 1):
                    current.append([idx[0], idx[k], idx[k + 1]])
            elif line.startswith("usemtl"):
                current = groups.setdefault(line[6:].strip(), [])
    v = np.asarray(verts, dtype=float).reshape(-1, 3)
    return v, [(k, np.asarray(fs, dtype=np.int64).reshape(-1, 3)) for k, fs in groups.items() if fs]


def _write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Write a minimal OBJ (only the vertices used by `faces`); MuJoCo computes the normals."""
    used, inv = np.unique(faces.ravel(), return_inverse=True)
    with open(path, "w") as f:
        f.write("# roloma_sim.meshes\n")
        np.savetxt(f, vertices[used], fmt="v %.6f %.6f %.6f")
        np.savetxt(f, inv.reshape(-1, 3) + 1, fmt="f %d %d %d")


# ---- decimation -------------------------------------------------------------------------------------
def _cluster(vertices: np.ndarray, faces: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertex clustering on a grid of size `cell` [m]: (new vertices, vertex map, kept-face mask)."""
    keys = np.floor((vertices - vertices.min(axis=0)) / cell).astype(np.int64)
    _, vmap, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    vmap = vmap.ravel()
    new_v = np.zeros((counts.size, 3))
    np.add.at(new_v, vmap, vertices)
    new_v /= counts[:, None]
    f = vmap[faces]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    # drop duplicated triangles (same vertex set)
    idx = np.flatnonzero(keep)
    if idx.size:
        _, first = np.unique(np.sort(f[idx], axis=1), axis=0, return_index=True)
        keep = np.zeros(len(f), dtype=bool)
        keep[idx[first]] = True
    return new_v, vmap, keep


def decimate(vertices: np.ndarray, faces: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reduce a mesh to at most `max_faces` triangles by vertex clustering (bisection on the cell size).

    Returns (vertices, vertex map old->new, kept-face mask); without decimation the map is the identity.
    """
    n = len(faces)
    if n <= max_faces:
        return vertices, np.arange(len(vertices)), np.ones(n, dtype=bool)
    extent = float(np.max(vertices.max(axis=0) - vertices.min(axis=0)))
    lo, hi = 1e-6, extent / 2.0
    best = _cluster(vertices, faces, hi)
    for _ in range(30):
        mid = np.sqrt(lo * hi)
        res = _cluster(vertices, faces, mid)
        if res[2].sum() <= max_faces:
            hi, best = mid, res
        else:
            lo = mid
        if hi / lo < 1.03:
            break
    return best


# ---- conversion -------------------------------------------------------------------------------------
def _run_assimp(src: Path, out_obj: Path) -> None:
    exe = assimp_executable()
    env = dict(os.environ)
    libdir = exe.parent.parent / "lib"
    env["LD_LIBRARY_PATH"] = f"{libdir}:{env['LD_LIBRARY_PATH']}" if env.get("LD_LIBRARY_PATH") else str(libdir)
    try:
        proc = subprocess.run([str(exe), "export", str(src), str(out_obj), "-jiv"], env=env,
                              capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as e:
        raise MeshConversionError(f"assimp failed on {src}: {e}") from e
    if proc.returncode != 0 or not out_obj.is_file():
        tail = (proc.stderr or proc.stdout or "").strip().splitlines()[-3:]
        raise MeshConversionError(f"assimp failed on {src} (exit {proc.returncode}): {' | '.join(tail)}")


def convert_mesh(src: Path, out_dir: Path, max_faces: int) -> MeshAsset:
    """Convert one Collada file into `out_dir` (merged OBJ, per-material OBJ parts, manifest.json).

    Raises MeshConversionError on any failure.
    """
    src = Path(src)
    if not src.is_file():
        raise MeshConversionError(f"mesh file not found: {src}")
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="roloma_assimp_") as tmp:
        raw = Path(tmp) / "raw.obj"
        _run_assimp(src, raw)
        vertices, groups = _read_obj(raw)
        colours = _read_mtl(raw.with_suffix(".mtl"), src.parent)
    if len(vertices) == 0 or not groups:
        raise MeshConversionError(f"{src} has no triangles after conversion")
    vertices = vertices @ _Y_UP_TO_Z_UP.T
    all_faces = np.concatenate([f for _, f in groups])
    if all_faces.max() >= len(vertices) or all_faces.min() < 0:
        raise MeshConversionError(f"{src}: face indices out of range")
    bounds = np.stack([vertices[np.unique(all_faces)].min(axis=0), vertices[np.unique(all_faces)].max(axis=0)])
    new_v, vmap, keep = decimate(vertices, all_faces, max_faces)
    parts: list[dict] = []
    merged: list[np.ndarray] = []
    start = 0
    for k, (mat, faces) in enumerate(groups):
        kept = vmap[faces[keep[start:start + len(faces)]]]
        start += len(faces)
        if len(kept) < 4:          # too small to matter (and MuJoCo rejects near-empty meshes)
            continue
        name = f"part{k}.obj"
        _write_obj(out_dir / name, new_v, kept)
        merged.append(kept)
        parts.append({"file": name, "material": mat, "faces": int(len(kept)),
                      "rgba": list(colours.get(mat, (0.6, 0.6, 0.6, 1.0)))})
    if not merged:
        raise MeshConversionError(f"{src}: nothing left after decimation")
    merged_faces = np.concatenate(merged)
    _write_obj(out_dir / "mesh.obj", new_v, merged_faces)
    manifest = {"version": CONVERTER_VERSION, "source": str(src), "file": "mesh.obj", "parts": parts,
                "bounds": bounds.tolist(), "faces": int(len(merged_faces)), "faces_source": int(len(all_faces))}
    (out_dir / "manifest.json").write_text(json.dumps(manifest, indent=1))
    return _asset_from_manifest(out_dir, manifest)


def _asset_from_manifest(d: Path, m: dict) -> MeshAsset:
    return MeshAsset(
        source=Path(m["source"]), path=d / m["file"],
        parts=tuple(MeshPart(d / p["file"], tuple(float(x) for x in p["rgba"]), int(p["faces"])) for p in m["parts"]),
        bounds=np.asarray(m["bounds"], dtype=float), faces=int(m["faces"]), faces_source=int(m["faces_source"]))


def _cache_key(src: Path, max_faces: int) -> str:
    st = src.stat()
    h = hashlib.sha1(f"{src.resolve()}|{st.st_mtime_ns}|{st.st_size}|{CONVERTER_VERSION}|{max_faces}".encode())
    return f"{re.sub(r'[^A-Za-z0-9_.-]', '_', src.stem)}-{h.hexdigest()[:16]}"


def cached_mesh(src: Path, max_faces: int, root: Path | None = None) -> MeshAsset:
    """The converted mesh of `src`, converting it (atomically, into the cache) if needed."""
    src = Path(src)
    if not src.is_file():
        raise MeshConversionError(f"mesh file not found: {src}")
    root = Path(root) if root is not None else cache_dir() / "meshes"
    final = root / _cache_key(src, max_faces)
    man = final / "manifest.json"
    if man.is_file():
        try:
            m = json.loads(man.read_text())
            if m.get("version") == CONVERTER_VERSION and all((final / p["file"]).is_file() for p in m["parts"]):
                return _asset_from_manifest(final, m)
        except (ValueError, KeyError):
            pass
        shutil.rmtree(final, ignore_errors=True)
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=root))
    try:
        convert_mesh(src, tmp, max_faces)
        try:
            os.rename(tmp, final)        # atomic; loses the race gracefully if another process won
        except OSError:
            if not (final / "manifest.json").is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return _asset_from_manifest(final, json.loads(man.read_text()))


def _default_max_faces() -> int:
    """config/sim.yaml meshes.max_faces."""
    from roloma_sim.settings import load_sim_settings

    return load_sim_settings().meshes.max_faces


@lru_cache(maxsize=8)
def _ensure(urdf_path: str, max_faces: int, root: str | None) -> tuple[tuple[str, MeshAsset], ...]:
    out = []
    for uri in urdf_visual_mesh_filenames(Path(urdf_path)):
        try:
            src = resolve_mesh_uri(uri, Path(urdf_path))
            out.append((uri, cached_mesh(src, max_faces, Path(root) if root else None)))
        except Exception as e:  # never crash: that link just has no visual mesh
            warnings.warn(f"roloma_sim.meshes: no visual mesh for '{uri}': {e}", RuntimeWarning, stacklevel=3)
    return tuple(out)


def ensure_mesh_assets(urdf_path: Path | str | None = None, max_faces: int | None = None,
                       root: Path | str | None = None) -> dict[str, MeshAsset]:
    """Convert (once) every visual mesh of the URDF; URDF mesh filename -> MeshAsset.

    Defaults: the robot's URDF (`roloma_planner.model.robot.load_robot()`), `meshes.max_faces` of
    config/sim.yaml, cache `cache_dir()/meshes`. Meshes that fail are missing from the result (warning).
    """
    if urdf_path is None:
        from roloma_planner.model.robot import load_robot

        urdf_path = load_robot().urdf_path
    mf = int(max_faces) if max_faces is not None else _default_max_faces()
    return dict(_ensure(str(Path(urdf_path).resolve()), mf, str(root) if root is not None else None))


def ensure_meshes(urdf_path: Path | str | None = None, max_faces: int | None = None,
                  root: Path | str | None = None) -> dict[str, Path]:
    """URDF mesh filename (as written in the URDF) -> converted OBJ path (merged, all materials)."""
    return {k: a.path for k, a in ensure_mesh_assets(urdf_path, max_faces, root).items()}


if __name__ == "__main__":  # `python -m roloma_sim.meshes` converts everything (e.g. at install time)
    import time

    t0 = time.perf_counter()
    assets = ensure_mesh_assets()
    for uri, a in assets.items():
        print(f"{a.faces_source:7d} -> {a.faces:6d} faces, {len(a.parts)} parts  {uri}")
    print(f"{len(assets)} meshes in {time.perf_counter() - t0:.1f} s, cache {cache_dir() / 'meshes'}",
          file=sys.stderr)
