"""Textures: mipmap pyramids (mipmap.py), filtered lookups (lookup.py), bump and normal
maps (bump.py), the shared surface entry of both backends (surface.py) and the packing of
a scene's textures into kernel arrays (atlas.py)."""
