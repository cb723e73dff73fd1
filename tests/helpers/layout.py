"""A stand-in for Blender's UILayout that records what a panel's draw() puts in it (panels
cannot be drawn headless): labels, operators with their properties, props, templates and
sub-layouts, so a test can read a panel's outline."""


class LayoutRecorder:
    def __init__(self, root=None, kind="panel"):
        self.root = root or self
        self.kind = kind
        if root is None:
            self.labels, self.ops, self.props, self.templates = [], [], [], []
        self.use_property_split = False
        self.use_property_decorate = True
        self.enabled = True
        self.active = True
        self.alert = False
        self.scale_y = 1.0

    def _child(self, kind):
        return LayoutRecorder(self.root, kind)

    def box(self, **kw):
        return self._child("box")

    def row(self, **kw):
        return self._child("row")

    def column(self, **kw):
        return self._child("column")

    def split(self, **kw):
        return self._child("split")

    def grid_flow(self, **kw):
        return self._child("grid")

    def panel(self, idname, **kw):
        return self._child("header"), self._child("body")

    def label(self, text="", **kw):
        self.root.labels.append(text)

    def separator(self, **kw):
        pass

    def operator(self, idname, **kw):
        props = type("Props", (), {})()
        props.text = kw.get("text")
        props.icon_value = kw.get("icon_value")          # a preview as the button's icon
        self.root.ops.append((idname, props))
        return props

    def prop(self, data, name, **kw):
        self.root.props.append((name, kw.get("text")))

    def prop_enum(self, data, name, value, **kw):
        self.root.props.append((name, value))

    def prop_search(self, data, name, *args, **kw):
        self.root.props.append((name, kw.get("text")))

    def template_icon(self, **kw):
        self.root.templates.append("icon")

    def template_color_ramp(self, *a, **kw):
        self.root.templates.append("ramp")

    def template_list(self, *a, **kw):
        self.root.templates.append("list")

    def template_preview(self, *a, **kw):
        self.root.templates.append("preview")


def draw_panel(panel_class, context):
    """A LayoutRecorder holding what ``panel_class`` drew with its sub-panels open (their
    headers too), or None when its poll says no."""
    import bpy
    layout = LayoutRecorder()
    if hasattr(panel_class, "poll") and not panel_class.poll(context):
        return None
    _draw(panel_class, context, layout, bpy)
    return layout


def _draw(panel_class, context, layout, bpy):
    panel = type("Panel", (), {"layout": layout})()
    if hasattr(panel_class, "draw_header"):
        panel_class.draw_header(panel, context)
    panel_class.draw(panel, context)
    for child in bpy.types.Panel.__subclasses__():
        if getattr(child, "bl_parent_id", None) == panel_class.bl_idname and \
                (not hasattr(child, "poll") or child.poll(context)):
            _draw(child, context, layout, bpy)
