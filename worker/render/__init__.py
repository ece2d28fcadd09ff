"""Pictures of a repair for people and viewers: the preview PNG (``preview.py``, drawn on the
CPU with numpy) and the overlay GLB (``overlay.py``, glTF through trimesh), both colouring
the result's faces by what made them (``kinds.py``)."""
