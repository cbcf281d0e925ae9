"""The workbench's panels: each builds one group of widgets and holds its callbacks.

A panel reads and changes the tab's :class:`~app.state.TabState`; what another panel must do
in response (rebuild the sliders, refresh the title) reaches it through the callables the tab
(:class:`~app.workbench.Workbench`) passes in.
"""
