"""The force-carrying contact network of a packing: contacts, rattlers, coordination, contact points.

Analysis side: works on any :class:`~quadrons.packing.Packing` (ours or another code's) and knows nothing of the
DEM, the cache or executors.

Definitions (the paper's Sections III-IV; DESIGN.md "Quadrons" and the ``summary.json`` keys):

* Force-carrying contacts: the packing's contact list when it has one (our DEM writes only force-carrying
  contacts); otherwise every pair whose overlap :math:`\\delta_{ij} = r_i + r_j - |x_j - x_i|` (minimum image)
  exceeds :math:`-\\mathrm{tol}`.
* Rattlers: grains with at most one force-carrying contact, removed **iteratively** (a grain left with <= 1
  contact by the removal of its neighbours is a rattler too) until none is left; the survivors are the 2-core of
  the contact graph. The single-pass count (grains with <= 1 contact in the full graph) is reported as well.
* :math:`\\bar z = 2 M' / N'`, with :math:`M'` the contacts between non-rattlers and :math:`N'` the non-rattlers.
* :math:`\\phi` = total disc area / box area; :math:`\\phi'` = non-rattler disc area / box area (exact; not
  :math:`(1-\\eta_r)\\phi`); :math:`\\eta_r` = rattlers / all grains.
* Contact point on the line of centres at :math:`x_i + (r_i - \\delta/2)\\,n_{ij}` (paper, Section II); grain
  centroid = mean of the grain's contact points.

Units: lengths in the packing's units (D0 = 1 for ours), areas in the same units squared.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .box import minimum_image_vectors
from .packing import Packing

__all__ = [
    "DEFAULT_TOL_FACTOR",
    "ContactNetwork",
    "contact_network",
    "contacts_from_geometry",
    "minimum_image",
    "contact_geometry",
    "ContactGeometry",
    "grain_centroids",
    "rattler_mask",
]

#: Default geometric contact tolerance, as a fraction of the mean diameter: pairs with overlap > -tol touch.
#: 1e-6 D is far below the mean overlap of our packings (about 1e-5 D at sigma_c/kn = 1e-5) and far above
#: the round-off of positions written with double precision.
DEFAULT_TOL_FACTOR = 1e-6


#: Minimum-image separations, orthogonal, tilted or bounded box: :func:`quadrons.box.minimum_image_vectors`
#: (kept here under its older name).
minimum_image = minimum_image_vectors


def _default_tol(packing: Packing, tol: float | None) -> float:
    if tol is None:
        return DEFAULT_TOL_FACTOR * 2.0 * float(np.mean(packing.radii))
    tol = float(tol)
    if not np.isfinite(tol):
        raise ValueError(f"contact tolerance must be finite; got {tol!r}")
    return tol


def contacts_from_geometry(packing: Packing, tol: float | None = None) -> np.ndarray:
    """Touching pairs of a periodic packing (orthogonal or tilted box), from geometry.

    Parameters
    ----------
    packing : Packing
        Any packing (its own contact list is ignored).
    tol : float, optional
        Length units. A pair touches if its overlap :math:`r_i + r_j - |x_j - x_i|` (minimum image) exceeds
        ``-tol``. Default: :data:`DEFAULT_TOL_FACTOR` x the mean diameter.

    Returns
    -------
    ndarray, shape (M, 2), int64
        Pairs (i, j), i < j, sorted lexicographically.

    Notes
    -----
    Candidates within the cut-off ``2 r_max + tol`` from :class:`scipy.spatial.cKDTree`, then the exact overlap
    test on them; no Python loop over grains. An orthogonal box uses the tree's periodic mode (``boxsize`` = the
    box; along a bounded axis a period too long for any pair to close through it); a tilted one, which that mode
    cannot represent, a plain tree over the grains and the images of those
    within the cut-off of the cell's edges (:func:`_candidate_pairs_tilted`).
    """
    from scipy.spatial import cKDTree

    tol = _default_tol(packing, tol)
    cutoff = 2.0 * float(packing.radii.max()) + max(tol, 0.0)
    if packing.tilt == 0.0:
        # cKDTree's periodic mode needs data in [0, L); Packing guarantees it. Along a bounded axis (positions in
        # [0, L]) the period is made 2 (L + cutoff): no pair is then closer through it than directly.
        box = np.array([packing.box[a] if packing.periodic[a] else 2.0 * (packing.box[a] + cutoff) for a in (0, 1)])
        tree = cKDTree(packing.positions, boxsize=box)
        pairs = tree.query_pairs(r=cutoff, output_type="ndarray").astype(np.int64, copy=False)
    else:
        pairs = _candidate_pairs_tilted(packing, cutoff)
    if pairs.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = np.sort(pairs, axis=1)
    i, j = pairs[:, 0], pairs[:, 1]
    d = packing.minimum_image(packing.positions[j] - packing.positions[i])
    dist = np.hypot(d[:, 0], d[:, 1])
    overlap = packing.radii[i] + packing.radii[j] - dist
    pairs = pairs[overlap > -tol]
    # lexicographic order through one int64 key (pairs are unique and j < N): the order np.lexsort gives, faster
    order = np.argsort(pairs[:, 0] * np.int64(packing.n_grains) + pairs[:, 1], kind="stable")
    return np.ascontiguousarray(pairs[order])


def _candidate_pairs_tilted(packing: Packing, cutoff: float) -> np.ndarray:
    """Pairs (i, j), i != j, of a tilted periodic packing with a lattice image of j within ``cutoff`` of i.

    The grains and their images within ``cutoff`` of the cell (:func:`quadrons.box.lattice_images`): every
    pair closer than the cut-off is then a pair of one grain and one grain or image of a plain
    :class:`scipy.spatial.cKDTree`.
    Each pair is returned once, unsorted.
    """
    from scipy.spatial import cKDTree

    x = packing.positions
    points, owner_all = packing.periodic_box.images(x, cutoff)
    n_real = x.shape[0]
    pairs = cKDTree(points).query_pairs(r=cutoff, output_type="ndarray").astype(np.int64, copy=False)
    pairs = pairs[(pairs[:, 0] < n_real) | (pairs[:, 1] < n_real)]
    pairs = owner_all[pairs]
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    pairs = np.sort(pairs, axis=1)
    # a pair across an edge is found twice (grain i with j's image, i's image with grain j): keep one. Sorting one
    # int64 key is much faster than np.unique(axis=0)
    key = pairs[:, 0] * np.int64(n_real) + pairs[:, 1]
    order = np.argsort(key, kind="stable")
    key = key[order]
    first = np.ones(key.shape[0], dtype=bool)
    first[1:] = key[1:] != key[:-1]
    return pairs[order[first]]


def rattler_mask(n_grains: int, contacts: np.ndarray) -> tuple[np.ndarray, int, int]:
    """Iterative rattler removal (the 2-core of the contact graph).

    Parameters
    ----------
    n_grains : int
        Number of grains N.
    contacts : ndarray, shape (M, 2), int
        Force-carrying contacts.

    Returns
    -------
    rattlers : ndarray, shape (N,), bool
        True for grains removed: those with <= 1 contact, repeatedly, until every remaining grain has >= 2
        contacts among the remaining ones.
    n_single_pass : int
        Grains with <= 1 contact in the full graph (the first peeling round alone).
    rounds : int
        Peeling rounds that removed at least one grain.

    Notes
    -----
    Each round is vectorised (``numpy.bincount`` over the contact list); the loop runs over rounds, whose number
    is the length of the longest dangling chain, not over grains.
    """
    contacts = np.asarray(contacts, dtype=np.int64).reshape(-1, 2)
    a, b = contacts[:, 0], contacts[:, 1]
    alive = np.ones(n_grains, dtype=bool)
    n_single = None
    rounds = 0
    while True:
        act = alive[a] & alive[b]
        deg = np.bincount(a[act], minlength=n_grains) + np.bincount(b[act], minlength=n_grains)
        remove = alive & (deg <= 1)
        if n_single is None:
            n_single = int(remove.sum())
        if not remove.any():
            break
        alive &= ~remove
        rounds += 1
    return ~alive, n_single, rounds


@dataclass(frozen=True, eq=False)
class ContactNetwork:
    """The force-carrying contact network of a packing and its coordination statistics.

    Attributes
    ----------
    n_grains : int
        All grains N.
    contacts : ndarray, shape (M, 2), int64
        Force-carrying contacts (i < j), rattler contacts included.
    forces : ndarray, shape (M, 2), float64, or None
        Force on i from j (None for geometric contacts or a packing without forces).
    from_geometry : bool
        True if ``contacts`` were derived from geometry (overlap > -tol) rather than read from the packing.
    tol : float or None
        The geometric tolerance used (length units), None if the packing's list was used.
    degree : ndarray, shape (N,), int64
        Contacts per grain in the full list.
    rattlers : ndarray, shape (N,), bool
        Iteratively removed grains (<= 1 contact).
    n_rattlers : int
        ``rattlers.sum()``.
    n_rattlers_single_pass : int
        Grains with <= 1 contact before any removal.
    peeling_rounds : int
        Rounds of the iterative removal.
    active : ndarray, shape (M,), bool
        Contacts between two non-rattlers.
    z_mean : float
        :math:`2 M'/N'` over non-rattlers (nan if every grain is a rattler).
    phi : float
        Total disc area / box area.
    phi_prime : float
        Non-rattler disc area / box area.
    rattler_fraction : float
        :math:`\\eta_r` = n_rattlers / n_grains.
    """

    n_grains: int
    contacts: np.ndarray
    forces: np.ndarray | None
    from_geometry: bool
    tol: float | None
    degree: np.ndarray
    rattlers: np.ndarray
    n_rattlers: int
    n_rattlers_single_pass: int
    peeling_rounds: int
    active: np.ndarray
    z_mean: float
    phi: float
    phi_prime: float
    rattler_fraction: float

    @property
    def n_nonrattlers(self) -> int:
        return self.n_grains - self.n_rattlers

    @property
    def n_active_contacts(self) -> int:
        """Contacts between non-rattlers, M'."""
        return int(self.active.sum())


def contact_network(packing: Packing, tol: float | None = None, from_geometry: bool | None = None) -> ContactNetwork:
    """Force-carrying contacts, rattlers and coordination of a packing.

    Parameters
    ----------
    packing : Packing
        Any packing.
    tol : float, optional
        Geometric contact tolerance (length units), used only when contacts come from geometry; see
        :func:`contacts_from_geometry`.
    from_geometry : bool, optional
        Force the source of contacts: True = geometry, False = the packing's list (error if it has none).
        Default: the packing's list if present, else geometry.

    Returns
    -------
    ContactNetwork
    """
    if from_geometry is None:
        from_geometry = packing.contacts is None
    if from_geometry:
        tol = _default_tol(packing, tol)
        contacts = contacts_from_geometry(packing, tol=tol)
        forces = None
    else:
        if packing.contacts is None:
            raise ValueError("the packing has no contact list; derive contacts from geometry")
        contacts = packing.contacts
        forces = packing.forces
        tol = None
    n = packing.n_grains
    rattlers, n_single, rounds = rattler_mask(n, contacts)
    degree = np.bincount(contacts[:, 0], minlength=n) + np.bincount(contacts[:, 1], minlength=n)
    active = ~rattlers[contacts[:, 0]] & ~rattlers[contacts[:, 1]]
    n_rat = int(rattlers.sum())
    n_live = n - n_rat
    m_live = int(active.sum())
    z_mean = 2.0 * m_live / n_live if n_live else float("nan")
    areas = np.pi * packing.radii**2
    phi_prime = float(np.sum(areas[~rattlers]) / packing.box_area)
    return ContactNetwork(
        n_grains=n,
        contacts=contacts,
        forces=forces,
        from_geometry=bool(from_geometry),
        tol=tol,
        degree=degree.astype(np.int64),
        rattlers=rattlers,
        n_rattlers=n_rat,
        n_rattlers_single_pass=n_single,
        peeling_rounds=rounds,
        active=active,
        z_mean=float(z_mean),
        phi=packing.phi,
        phi_prime=phi_prime,
        rattler_fraction=n_rat / n,
    )


@dataclass(frozen=True, eq=False)
class ContactGeometry:
    """Per-contact geometry (all arrays aligned with the contact list, shape (M,) or (M, 2)).

    Attributes
    ----------
    branch : ndarray, (M, 2)
        Minimum-image vector :math:`x_j - x_i` (length units).
    distance : ndarray, (M,)
        :math:`|x_j - x_i|`.
    overlap : ndarray, (M,)
        :math:`\\delta = r_i + r_j - |x_j - x_i|` (positive when the discs interpenetrate).
    normal : ndarray, (M, 2)
        Unit vector from i to j.
    points : ndarray, (M, 2)
        Contact points :math:`x_i + (r_i - \\delta/2) n`, expressed in grain i's image (not wrapped into the box).
    """

    branch: np.ndarray
    distance: np.ndarray
    overlap: np.ndarray
    normal: np.ndarray
    points: np.ndarray


def contact_geometry(packing: Packing, contacts: np.ndarray) -> ContactGeometry:
    """Branch vectors, overlaps, normals and contact points (paper, Section II) of the given contacts.

    Parameters
    ----------
    packing : Packing
        The packing (positions, radii, box).
    contacts : array_like of int, shape (M, 2)
        Grain pairs (i, j); the branch vector points from i to j.

    Returns
    -------
    ContactGeometry
        Arrays aligned with ``contacts``.

    Raises
    ------
    ValueError
        A contact joins two coincident centres.
    """
    contacts = np.asarray(contacts, dtype=np.int64).reshape(-1, 2)
    i, j = contacts[:, 0], contacts[:, 1]
    branch = packing.minimum_image(packing.positions[j] - packing.positions[i])
    distance = np.hypot(branch[:, 0], branch[:, 1])
    if np.any(distance == 0):
        k = int(np.flatnonzero(distance == 0)[0])
        raise ValueError(f"contact {k} {contacts[k].tolist()} joins two coincident centres")
    overlap = packing.radii[i] + packing.radii[j] - distance
    normal = branch / distance[:, None]
    points = packing.positions[i] + (packing.radii[i] - overlap / 2)[:, None] * normal
    return ContactGeometry(branch=branch, distance=distance, overlap=overlap, normal=normal, points=points)


def grain_centroids(packing: Packing, contacts: np.ndarray, geometry: ContactGeometry | None = None) -> np.ndarray:
    """Grain centroids: the mean of each grain's contact points (paper, Section II).

    Parameters
    ----------
    packing : Packing
    contacts : ndarray, shape (M, 2)
        The contacts to use (normally those between non-rattlers).
    geometry : ContactGeometry, optional
        Precomputed :func:`contact_geometry` of ``contacts``.

    Returns
    -------
    ndarray, shape (N, 2)
        Centroid of each grain, in the image of its centre (not wrapped); a grain without contacts gets its centre.
    """
    contacts = np.asarray(contacts, dtype=np.int64).reshape(-1, 2)
    if geometry is None:
        geometry = contact_geometry(packing, contacts)
    n = packing.n_grains
    i, j = contacts[:, 0], contacts[:, 1]
    r = packing.radii
    arm_i = (r[i] - geometry.overlap / 2)[:, None] * geometry.normal  # contact point - x_i
    arm_j = -(r[j] - geometry.overlap / 2)[:, None] * geometry.normal  # contact point - x_j
    count = np.bincount(i, minlength=n) + np.bincount(j, minlength=n)
    offset = np.zeros((n, 2))
    for axis in range(2):
        offset[:, axis] = np.bincount(i, weights=arm_i[:, axis], minlength=n) + np.bincount(
            j, weights=arm_j[:, axis], minlength=n
        )
    has = count > 0
    offset[has] /= count[has, None]
    return packing.positions + offset
