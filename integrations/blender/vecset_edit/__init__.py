"""VecSet-Edit for Blender: edit a mesh from one painted view through a `vecset serve` server.

The bpy layer lives in core.py (functions, usable from scripts) and ui.py (preferences, panel,
operators); client.py, convention.py, png.py and glb.py need no Blender and can be imported
anywhere. Blender 4.2 and later install the add-on as an extension from blender_manifest.toml;
earlier versions read bl_info below (keep the two's name and version the same).
"""

bl_info = {
    "name": "VecSet-Edit",
    "author": "vecset",
    "version": (0, 1, 0),
    "blender": (3, 4, 0),
    "location": "3D Viewport > Sidebar (N) > vecset",
    "description": "Edit the selected mesh from a painted view with a vecset serve server",
    "category": "3D View",
}


def register():
    """Registers the properties, operators and the panel."""
    from . import ui
    ui.register()


def unregister():
    """Removes what register() added and stops a running poll."""
    from . import ui
    ui.unregister()
