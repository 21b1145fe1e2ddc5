"""Neural fields: hash encoding, density / SDF field with appearance heads, water medium, baseline."""

from seafuse_recon.fields.field import FieldOutputs, ReconField
from seafuse_recon.fields.hash_encoding import HashEncoding
from seafuse_recon.fields.vanilla import VanillaNeRF
from seafuse_recon.fields.water import WaterMedium

__all__ = ["FieldOutputs", "HashEncoding", "ReconField", "VanillaNeRF", "WaterMedium"]
