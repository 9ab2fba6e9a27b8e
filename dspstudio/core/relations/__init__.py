"""Relation matrices of an assembly (METHOD section 2): IF, CF, CS and CT from triangle meshes.

Interference-free (IF), exact over the whole sweep. Part k translating along d collides with
part i when a face of k looking forward (normal . d > 0) sees, in the projection onto the plane
orthogonal to d, a face of i looking backward (normal . d < 0) that lies ahead of it. Both faces
are planar, so over the overlap of their projections (a convex polygon, clipped exactly) the
depth difference is linear and its extremes are at the polygon's vertices. A face pair blocks when
the overlap has a width above `lateral_tol` (touching edges and sliding faces do not block) and
the face of i is ahead of the face of k (or touches it). A face of i entered behind k's front
face (an overlap already in the assembled state, up to `overlap_depth` deep) blocks only where
the overlap grows: where no other face of either part lies between the two along the motion
(a screw pressed sideways into its thread), not where one does (stacked thin parts, a screw
sliding out of its tapped hole). No sampled steps: a thin part cannot be jumped over.

Tolerances follow the meshes: each face carries the chord error of the curved surface it
tessellates (`chord_errors`, from the angles between neighbouring facets and their widths), and
an overlap between two facets no wider than their summed errors is tessellation, not material
(a 24-gon boss in a 26-gon hole overlaps it by the chord error along its facets, and more
where an exporter twisted the tessellation). Flat faces away from curved ones are exact.

Constraint-free (CF), 12 small moves of size `clearance`. Contacts are face pairs with opposing
normals whose projections onto the plane of k's face overlap where the gap between them is
within [-overlap_depth, clearance]. A move blocks when at a vertex of such a contact polygon the
move pushes k's surface into i's (less the gap where there is one) by more than `move_tol`.
The surface normal there is interpolated from the corners of the facet over smooth (curved)
surfaces and is the facet normal on flat ones, so a tessellated cylinder turns in its tessellated
hole as the true one does, while a plate tipping on a plate is blocked.

Indexing everywhere: `M[j, i, k]` = part k moving relative to part i.


The modules: geometry (meshes, tolerances, directions), clipping (2-D polygons),
boxes (the narrow phase's box hierarchy), sweeps (IF), contacts (CF, CS, CT), scheduling
(tasks, chunks, the matrices), axes (a fastener's own axis).
"""

from dspstudio.core.relations.axes import (  # noqa: F401
    _box_in,
    axis_free,
    axis_moves,
    rotate_geometry,
)
from dspstudio.core.relations.boxes import (  # noqa: F401
    _SPREAD,
    LEAF,
    _leaf_boxes,
    _leaves,
    _pair_chunks,
    _sweep_pairs,
    _tri_pairs,
)
from dspstudio.core.relations.clipping import (  # noqa: F401
    THIN,
    _clip_xy,
    _in_plane,
    clip_halfplane,
    clip_triangle,
    noise_diameter,
    polygon_width,
    thin_pairs,
)
from dspstudio.core.relations.contacts import (  # noqa: F401
    CONTACT_CHUNK,
    _face_frames,
    _face_pair_chunks,
    _face_pairs,
    _move_rates,
    _near_pairs,
    _slab_box,
    contact_moves,
)
from dspstudio.core.relations.geometry import (  # noqa: F401
    DIRECTION_VECTORS,
    DIRECTIONS,
    FAN_DEGREE,
    MOVES,
    PartGeometry,
    RelationSettings,
    _barycentric,
    _corner_angles,
    chord_errors,
    corner_normals,
    pair_tolerance,
    part_geometry,
    tolerances,
)
from dspstudio.core.relations.scheduling import (  # noqa: F401
    Relations,
    _chunk,
    assemble,
    broad_phase,
    relations,
    run_tasks,
    task_chunks,
)
from dspstudio.core.relations.sweeps import (  # noqa: F401
    _batches,
    _face_between,
    _facing,
    _overlap_grows,
    _plane_depth,
    _tri_normals,
    blocked_translation,
)
