"""Data sources users call by name: public motion-capture corpora and synthetic data.

``load(name)`` downloads a registered public corpus once (pinned URLs, sha256-checked, through
``keras.utils.get_file``) and returns its local directory of BVH files; ``list_datasets()``
names them; ``get_corpus(name)`` gives the registry entry (licence, citation, files, whether it
is verified); ``dataset_path(name)`` is the folder a corpus goes in (offline, place its files
there by hand) and ``verify(name)`` checks what is there, downloading nothing.
``make_synthetic`` writes procedural takes for quick experiments.

Example:
    >>> import motionzoo
    >>> motionzoo.datasets.list_datasets()
    ['100style', 'bandai_namco_1', 'bandai_namco_2', 'cmu', 'lafan1']
    >>> path = motionzoo.datasets.load("bandai_namco_1", accept_licence=True)   # doctest: +SKIP
    >>> paths = motionzoo.datasets.make_synthetic("synthetic", n_files=8, n_frames=1200)  # doctest: +SKIP
"""
from motionzoo.data.corpora import (
    Corpus,
    DatasetError,
    RemoteFile,
    UnknownDatasetError,
    get_corpus,
    list_datasets,
    registry,
)
from motionzoo.data.download import (
    ChecksumError,
    DownloadError,
    LicenceNotAcceptedError,
    UnverifiedDatasetError,
    Verification,
    dataset_path,
    default_data_dir,
    load,
    verify,
)
from motionzoo.data.synthetic import KINDS, make_synthetic, synthetic_skeleton

__all__ = ["load", "verify", "dataset_path", "Verification", "list_datasets", "get_corpus", "registry",
           "default_data_dir", "Corpus",
           "RemoteFile", "DatasetError", "UnknownDatasetError", "LicenceNotAcceptedError",
           "UnverifiedDatasetError", "ChecksumError", "DownloadError",
           "make_synthetic", "synthetic_skeleton", "KINDS"]
