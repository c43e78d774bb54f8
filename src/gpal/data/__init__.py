"""Stage 1, the inputs: raw files obtained and verified (:mod:`.raw`), the DEM derived
from them (:mod:`.dem`), and the surfaces a rover maps, as truth on a grid
(:mod:`.surfaces`, raster crops in :mod:`.lunar`, the grid in :mod:`.grid`), with the
surface catalog shipped beside them.
"""
