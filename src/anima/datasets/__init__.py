"""Every dataset anima can use: where it lives under the data root, its license and citation, whether it is
present and complete (file checksums), and how to get it (``anima data list`` / ``anima data fetch``)."""

from anima.datasets.registry import DATASETS, Dataset, dataset_for_path, get_dataset

__all__ = ["DATASETS", "Dataset", "dataset_for_path", "get_dataset"]
