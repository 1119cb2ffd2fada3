"""Deprecated alias of :mod:`motionzoo.runs` (kept for one release; import from there).

``motionzoo.training`` was one module holding the run directory, its lock, callbacks, data
fingerprints, config checks, resume planning and the data-parallel follower; they are now the
modules of the :mod:`motionzoo.runs` package. Every name this module had is re-exported here from
its new module. Importing it warns ``DeprecationWarning`` once.

Example:
    >>> from motionzoo.runs import train_run, load_run, run_splits   # instead of motionzoo.training
"""
from __future__ import annotations

import warnings

from motionzoo.runs.callbacks import (  # noqa: F401
    _Checkpoint,
    _HistoryCSV,
    _iterations,
    _plain,
    _ResumableEarlyStopping,
    _TimeBudget,
)
from motionzoo.runs.checks import (  # noqa: F401
    _check_model_argument,
    _check_positive,
    _check_strings,
    _whole,
    check_config,
)
from motionzoo.runs.directory import (  # noqa: F401
    _RUN_FILES,
    _TRAINED_FILES,
    BEST_MODEL,
    HISTORY,
    LAST_MODEL,
    LOCK,
    METRICS,
    NORMALIZER,
    PENDING_BEST,
    RUN_CONFIG,
    SKELETON,
    SPLITS,
    STATE,
    SYNTHETIC_DATA,
    Run,
    _attach_conventions,
    _load_model,
    _load_normalizer,
    _pending_best,
    _read_history,
    _read_run_config,
    _read_state,
    _rewrite_training,
    _run_conventions,
    _save_model,
    _settle_pending_best,
    _truncate_history,
    _write_json,
    _write_skeleton,
    check_writable,
    load_run,
)
from motionzoo.runs.errors import (  # noqa: F401
    RunError,
    TrainingDiverged,
    TrainingInterrupted,
)
from motionzoo.runs.fingerprint import (  # noqa: F401
    _absolute,
    _data_source,
    _describe,
    _run_source,
    data_fingerprint,
)
from motionzoo.runs.follower import (  # noqa: F401
    _Handshake,
    _plan_message,
    _receive_state,
    _reseed_for_rank,
    _train_follower,
)
from motionzoo.runs.lock import (  # noqa: F401
    RunLock,
    _pid_alive,
)
from motionzoo.runs.plan import (  # noqa: F401
    _DEFAULT_EPOCHS,
    _DEFAULT_PATIENCE,
    _QUALITY_DEFAULTS,
    SPLIT_FIELDS,
    _nothing_to_train,
    _override_value,
    _Plan,
    _plan_new,
    _plan_resume,
    _plan_splits,
    _progress,
    _recipe_reference,
    _resume_differences,
    _short_list,
    _small_data_warnings,
    _split_file,
    describe_run,
    make_splits,
    overlap_lines,
    read_splits,
    run_splits,
)
from motionzoo.runs.staging import (  # noqa: F401
    _Place,
)
from motionzoo.runs.train import (  # noqa: F401
    _choose_monitor,
    _continue_run,
    _finish_run,
    _fit_callbacks,
    _interrupted,
    _joint_map_config,
    _kept_metrics,
    _motion_quality,
    _repair_best,
    _start_run,
    _train_locked,
    train_run,
)

warnings.warn("motionzoo.training is deprecated and goes away in the next release: import from "
              "motionzoo.runs (train_run, load_run, run_splits, RunError, ...)", DeprecationWarning,
              stacklevel=2)
