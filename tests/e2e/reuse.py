"""Reset a workbench tab to what a fresh tab shows, through the app's own controls, and tell
whether it does (the browser tests' ``default_tab``, tests/e2e/conftest.py).

Opening a tab costs seconds (Plotly's script and viser's client are loaded and run again); a
reset costs a session load. A tab is reused only when, after the reset, its snapshot
(:data:`SNAPSHOT`) is a fresh tab's.
"""

from __future__ import annotations

from .helpers import click, select_option, tab

#: The folders of the control panel (app/panels), whose expanded state a reset restores.
FOLDERS = ("Data and fit", "Session", "Structure", "Play operators (r_i, w_hi)",
           "Dead-zone operators (d_j, w_sj)", "Rate coefficients (c_i)", "Mapping constant c (eq. 23)",
           "Loop delay", "Excitation", "Simulated actuator", "Export", "Tables (batch, sweep)")
#: What a user sees of a tab, notifications counted but not read: the status line's lines (times and autosave
#: file names masked), the rest of the page's text, the visible boxes' values and buttons (with
#: whether they are enabled), every slider's value, which folders are expanded and the figures
#: drawn (title and trace lengths). The list of autosaves (its note and the *Autosaves* box) is
#: masked: it shows the sessions folder, not the tab (a fresh tab lists the autosaves in the
#: folder when it opens, which the earlier tests' autosaves change), and :func:`reset` refreshes it.
SNAPSHOT = """(folders) => {
    const mask = s => s.replace(/\\d\\d:\\d\\d:\\d\\d/g, 'T').replace(/autosave\\/[^)\\s]+/g, 'autosave/F')
        .replace(/Newest autosave: [^\\n]*|No autosaves to restore\\./g, 'AUTOSAVES');
    const listLabel = Array.from(document.querySelectorAll('label')).find(l => l.textContent === 'Autosaves');
    const listId = listLabel ? listLabel.htmlFor : null;
    const note = e => e.closest('.mantine-Notification-root');
    const shown = e => { const r = e.getBoundingClientRect(); return r.width > 0 && r.height > 0; };
    const small = document.querySelector('small');
    const status = small ? mask(small.innerText).split('\\n') : [];
    let text = document.body.innerText;
    for (const n of document.querySelectorAll('.mantine-Notification-root'))
        text = text.replace(n.innerText, '');
    if (small) text = text.replace(small.innerText, '');
    const fold = folders.map(t => {
        const title = Array.from(document.querySelectorAll('.mantine-Paper-root')).find(
            p => p.textContent.trim() === t);
        const box = title && title.parentElement.closest('.mantine-Paper-root');
        return box ? box.getBoundingClientRect().height > title.getBoundingClientRect().height + 10 : null;
    });
    return {
        status: status,
        text: mask(text).split('\\n').map(l => l.trim()).filter(l => l).join('\\n'),  // blank lines vary
        inputs: Array.from(document.querySelectorAll('input, textarea')).filter(
            e => e.type !== 'file' && e.type !== 'hidden' && !note(e) && shown(e)).map(
            e => e.type === 'checkbox' ? e.checked : listId && e.id === listId ? 'AUTOSAVES' : e.value),
        buttons: Array.from(document.querySelectorAll('button')).filter(b => !note(b) && shown(b)).map(
            b => [b.innerText.trim(), b.disabled]),
        sliders: Array.from(document.querySelectorAll('[role=slider]')).map(
            s => s.getAttribute('aria-valuenow')),
        folders: fold,
        // notifications left on screen (viser's WebGL notice aside): an upload's progress has
        // no close button, so a tab that still shows one is not a fresh tab
        notes: Array.from(document.querySelectorAll('.mantine-Notification-root')).filter(
            n => !/webgl/i.test(n.innerText)).length,
        figures: Array.from(document.querySelectorAll('.js-plotly-plot')).filter(shown).map(
            d => [(d.layout && d.layout.title && d.layout.title.text) || '',
                  d._fullData ? d._fullData.map(t => t.y ? t.y.length : 0) : null]),
    };
}"""
#: The status lines a reset leaves: its own message, and the autosave of the loaded session.
RESET_STATUS = ("Session loaded (T): Session 'default' loaded.", "Autosaved at T (autosave/F).")
#: What differs (a list of the snapshot's keys) between the tab and a fresh tab's snapshot
#: (``ref``), the reset's status lines allowed.
SAME_AS_FRESH = """([ref, folders, allowed]) => {
    const now = (""" + SNAPSHOT + """)(folders);
    const diff = Object.keys(ref).filter(
        k => k !== 'status' && JSON.stringify(now[k]) !== JSON.stringify(ref[k]));
    if (!now.status.includes(allowed[0]) || !now.status.every(l => allowed.includes(l))) diff.push('status');
    return diff;
}"""
#: True when the tab shows what a fresh tab shows (a predicate for ``wait_for_function``, which
#: waits for a truthy value: an empty list of differences would not do).
IS_FRESH = "(args) => (" + SAME_AS_FRESH + ")(args).length === 0"
#: Mark the notifications on screen, so that the reset's own is told from them.
MARK_NOTES = """() => { for (const n of document.querySelectorAll('.mantine-Notification-root'))
    n.dataset.e2eOld = '1'; }"""
NEW_NOTE = """(text) => Array.from(document.querySelectorAll('.mantine-Notification-root')).some(
    n => !n.dataset.e2eOld && n.innerText.includes(text))"""
#: Close the notifications of earlier tests and the reset's own (viser's WebGL notice stays, as
#: in a fresh tab).
CLOSE_NOTES = """() => { for (const n of document.querySelectorAll('.mantine-Notification-root'))
    if (!/webgl/i.test(n.innerText)) { const b = n.querySelector('button.mantine-Notification-closeButton');
        if (b) b.click(); } }"""


def _fold_as(page, ref: dict) -> dict:
    """Collapse or expand the folders that differ from ``ref``'s (a folder's title toggles it);
    the snapshot taken before."""
    now = page.evaluate(SNAPSHOT, list(FOLDERS))
    for title, is_open, was_open in zip(FOLDERS, now["folders"], ref["folders"], strict=True):
        if is_open is not None and was_open is not None and is_open != was_open:
            page.get_by_text(title, exact=True).first.click()
    return now


def reset(page, ref: dict, timeout: int = 10_000) -> bool | list:
    """Make ``page`` show what a fresh tab shows, through the app's own controls: close the
    notifications, collapse or expand the folders as a fresh tab has them, show the Loop view,
    load the default session with *Load selected session* and list the sessions folder's
    autosaves now with *Refresh the autosave list*; then wait until the tab's snapshot is
    a fresh tab's (``ref``), at most ``timeout`` ms. True when it is, else what still differs (or
    the error). A status line that was there before the load and is still there after it (no
    control clears it) is refused at once."""
    from playwright.sync_api import Error as PlaywrightError

    try:
        page.evaluate(CLOSE_NOTES)
        before = _fold_as(page, ref)["status"]
        tab(page, "Loop")
        page.evaluate(MARK_NOTES)
        select_option(page, "Saved sessions", "default")
        click(page, "Load selected session")
        page.wait_for_function(NEW_NOTE, arg="Session 'default' loaded.", timeout=30_000)
        click(page, "Refresh the autosave list")  # what a tab opened now lists
        page.evaluate(CLOSE_NOTES)
        now = _fold_as(page, ref)  # the load may have moved folders (a record's folder goes to the top)
        kept = [line for line in now["status"] if line in before and line not in RESET_STATUS]
        if kept:  # a status line the load left as it was (a fit's summary, an experiment's end)
            return ["status", *kept]  # stays until its own event: refused at once, not after the wait
        try:
            page.wait_for_function(IS_FRESH, arg=[ref, list(FOLDERS), list(RESET_STATUS)],
                                   timeout=timeout)
        except PlaywrightError:
            return page.evaluate(SAME_AS_FRESH, [ref, list(FOLDERS), list(RESET_STATUS)]) or ["timeout"]
        return True
    except PlaywrightError as e:
        return [str(e).splitlines()[0]]
