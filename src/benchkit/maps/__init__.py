"""Maps stage: reduced test points -> versioned torque-loss / efficiency maps -> lookup.

- :mod:`benchkit.maps.build`: points table -> :class:`~benchkit.maps.build.MapSet`
  (per speed band of Eq. 45: ratio x torque grids of loss, bounds, uncertainty, flags).
- :mod:`benchkit.maps.lookup`: the registered lookup methods ``piecewise`` (Eq. 45) and
  ``interpolated``, with the documented extrapolation rule (see ``docs/maps.md``).
- :mod:`benchkit.maps.artefact`: write / read immutable, hashed artefact versions.
- :mod:`benchkit.maps.export`: VECTO ``.vtlm`` and CSV.
- :mod:`benchkit.maps.plots`: the paper's Figures 4-6 (imports matplotlib; import lazily).

Nothing here imports :mod:`benchkit.sim`.
"""

from benchkit.maps.artefact import MapArtefact, load_lookup, maps_dir, read_artefact
from benchkit.maps.build import MapSet, build_maps
from benchkit.maps.lookup import LOOKUP_METHODS, MapLookup, get_lookup

__all__ = [
    "LOOKUP_METHODS",
    "MapArtefact",
    "MapLookup",
    "MapSet",
    "build_maps",
    "get_lookup",
    "load_lookup",
    "maps_dir",
    "read_artefact",
]
