"""Register your own model and use the zoo machinery (build, training, generation, metrics).

    python examples/custom_model.py --epochs 2

A builder receives the resolved config and the data's shape; it reads its hyperparameters from the
config (here a dict; a YAML file works the same) and returns a MotionModel, which gives it the
stateful single-step generation for free.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import motionzoo  # selects Keras' torch backend

# isort: split

import keras

from motionzoo.models import MotionLSTM, MotionModel

CONFIG = {
    "name": "lstm_wide_shallow",
    "builder": "lstm_wide_shallow",
    "description": "One wide LSTM layer with a two-layer MLP head.",
    "reference": "examples/custom_model.py",
    "architecture": {"units": 64, "head_units": 64},
    "optimizer": {"class_name": "Adam", "config": {"learning_rate": 1e-3}},
    "loss": "mse",
    "data": {"window": 60, "step": 30, "batch_size": 16, "targets": "next"},
}


@motionzoo.register_model("lstm_wide_shallow", config=CONFIG, overwrite=True)
def lstm_wide_shallow(config, *, input_dim, window, skeleton=None, normalizer=None):
    arch = config["architecture"]
    recurrent = [MotionLSTM(arch["units"], recurrent_activation="sigmoid")]
    head = [keras.layers.Dense(arch["head_units"], activation="relu"), keras.layers.Dense(input_dim)]
    return MotionModel(recurrent, head, input_dim=input_dim, window=window)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--epochs", type=int, default=5)
    parser.add_argument("--units", type=int, default=64)
    args = parser.parse_args(argv)

    print("registered:", motionzoo.list_models("lstm_wide*"))
    paths = motionzoo.datasets.make_synthetic(Path(tempfile.mkdtemp()), n_files=4, n_frames=400)
    train, val, test = motionzoo.split(paths, val=0.2, test=0.2, window=60, step=30, batch_size=16)
    model = motionzoo.build("lstm_wide_shallow", dataset=train, units=args.units)
    model.fit(train, validation_data=val, epochs=args.epochs,
              callbacks=[motionzoo.MotionQuality(val, n_frames=30, n_seeds=4)])
    seeds, truth = test.seeds(4, 60)
    # build(..., dataset=train) gave the model its conventions: generate uses its normaliser
    generated = motionzoo.generate(model, seeds, 60, mode="stateful")
    ijv = motionzoo.metrics.ijv(generated, test.parents, reference=seeds[:, 0]).mean()
    print(f"generated {generated.shape}; mean IJV {ijv:.3f} (units of the data)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
