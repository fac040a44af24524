# SPDX-License-Identifier: GPL-3.0-or-later
"""Long operators made of steps: run at once from scripts, or from a timer in the UI with
progress in the status bar and Esc to cancel (leaving nothing half-made)."""


class SteppedOperator:
    """Mix-in. The operator defines ``_start(context) -> bool`` (False: cancelled, reported),
    ``_step(context) -> bool`` (True once the last step is done), ``_finish(context)`` and
    ``_abort(context, message=None)`` (undo what the steps made)."""

    #: exceptions a step may raise to abort with their message
    step_errors = ()
    #: prefix of that message, e.g. "Bake failed: "
    failure_prefix = ""
    #: status bar text while the modal run goes on
    status_text = ""
    #: warning after Esc
    cancel_message = ""
    steps_per_tick = 4

    def execute(self, context):
        if not self._start(context):
            return {'CANCELLED'}
        try:
            while not self._step(context):
                pass
        except self.step_errors as exc:
            return self._abort(context, f"{self.failure_prefix}{_text(exc)}")
        return self._finish(context)

    def invoke(self, context, event):
        if context.window is None:
            return self.execute(context)
        if not self._start(context):
            return {'CANCELLED'}
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.001, window=context.window)
        wm.modal_handler_add(self)
        context.workspace.status_text_set(self.status_text)
        return {'RUNNING_MODAL'}

    def modal(self, context, event):
        if event.type == 'ESC':
            self._end_modal(context)
            self.report({'WARNING'}, self.cancel_message)
            return self._abort(context)
        if event.type != 'TIMER':
            return {'RUNNING_MODAL'}
        try:
            for _ in range(self.steps_per_tick):
                if self._step(context):
                    self._end_modal(context)
                    return self._finish(context)
        except self.step_errors as exc:
            self._end_modal(context)
            return self._abort(context, f"{self.failure_prefix}{_text(exc)}")
        return {'RUNNING_MODAL'}

    def _end_modal(self, context):
        context.window_manager.event_timer_remove(self._timer)
        context.workspace.status_text_set(None)


def _text(exc):
    if isinstance(exc, MemoryError):
        return "not enough memory (everything made so far was removed)"
    return str(exc)
