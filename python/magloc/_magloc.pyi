"""The compiled core; the public names are documented in magloc/__init__.pyi."""
from . import Localizer as Localizer, Recording as Recording, Rig as Rig
from . import field as field, sim as sim, simulate as simulate
