"""What the model node says on /diagnostics: pure functions of its state, no ROS.

One DiagnosticStatus ``ctr_model: prediction``: a level and message for the followed
equilibrium, and key values: the solution (lambda, stability margin, equilibria, branch,
which path answered (``exact`` two-tube or ``general``), whether the tubes snapped, joint
values, twist, disk reading, solve time), the counters (commands accepted,
superseded, rejected by subject and kind, predictions, solve failures, markers) and the
reading model's state.
"""
from __future__ import annotations

__all__ = ['level', 'solution_values', 'reading_values', 'rejection_values',
           'history_failure_values', 'overwritten_values']


def level(solution, solve_failures: int, rejected: int, history_failures: int = 0,
          last_history_failure: str = '') -> tuple[str, str]:
    """(level name, message) of the node's status."""
    if solution is None:
        name, message = 'STALE', 'no prediction yet'
    elif solve_failures:
        name, message = 'ERROR', f'{solve_failures} solves failed'
    elif history_failures:
        name, message = 'ERROR', (f'the reading history failed {history_failures} times, '
                                  f'last: {last_history_failure}')
    elif not solution.stable:
        name, message = 'WARN', 'the followed equilibrium is unstable (snap expected)'
    elif solution.snapped:
        name, message = 'OK', 'the tubes snapped to another equilibrium on the way to this input'
    elif len(solution.equilibria) > 1:
        name, message = 'OK', f'{len(solution.equilibria)} equilibria at this input'
    else:
        name, message = 'OK', 'predicting'
    if rejected:
        message += f'; {rejected} commands rejected'
    return name, message


def solution_values(solution, disk_reading) -> dict:
    """The last prediction (none before the first)."""
    if solution is None:
        return {}
    return {
        'lambda': solution.stability_number,
        'stability_margin': solution.stability_margin,
        'unique_for_all_inputs': solution.unique_for_all_inputs,
        'equilibria': len(solution.equilibria),
        'branch': solution.branch,
        'branch_stable': solution.stable,
        'path': solution.path,
        'snapped': solution.snapped,
        'rotation': solution.rotation,
        'translation': solution.translation,
        'distal_twist': solution.distal_twist,
        'disk_reading': disk_reading,
        'solve_time_ms': solution.solve_time * 1e3,
    }


def reading_values(models, history, resets: int) -> dict:
    """The reading model (ctr_model.reading.ReadingModels) and its history's state."""
    values = {'reading_model': models.kind}
    if history is None or history.state is None:
        values['reading_elements'] = 0
        return values
    state = history.state
    values.update({
        'reading_elements': 0 if models.current is None else models.current.size,
        'reading_state_elastic_twist': state.elastic_twist,
        'reading_state_reading': state.reading,
        'reading_offset': state.offset,
        'reading_history_steps': history.steps,
        'reading_history_solves': history.solves,
        'reading_history_resets': resets,
        'reading_failures': models.failures,
    })
    return values


def overwritten_values(count: int | None, unknown: str | None) -> dict:
    """Commands DDS overwrote in the subscriptions' histories before the node took them:
    every command sent is accepted, rejected or overwritten.
    """
    if count is None:
        return {'commands_overwritten': 'unknown', 'commands_overwritten_unknown': unknown}
    return {'commands_overwritten': count}


def history_failure_values(failures: int, last: str, self_resets: int,
                           not_predicted: int) -> dict:
    """The reading history's failures: how many, the last one's reason and what followed,
    how often it relaxed itself, and how many predictions had no reading (NaN).
    """
    values = {'reading_history_failures': failures,
              'reading_history_self_resets': self_resets,
              'readings_not_predicted': not_predicted}
    if last:
        values['reading_history_last_failure'] = last
    return values


def rejection_values(rejected, kinds: dict[str, int]) -> dict:
    """Rejected commands by subject and by kind, and the last reason."""
    values = {f'rejected.{subject}': count for subject, count in sorted(rejected.by_subject.items())}
    values.update({f'rejected_kind.{kind}': count for kind, count in sorted(kinds.items())})
    if rejected.last:
        values['last_rejection'] = rejected.last
    return values
