"""Instantaneous Topological Map (Jockusch & Ritter 1999) as used by Deep ICAC (Sec. 2.3.1).

The map partitions feature space into regions (nodes); each node carries a stable id so that
callers can keep per-node state (the local predictors) across node deletions.
"""

from __future__ import annotations

import numpy as np


class ITM:
    """Growing map of nodes w_i and undirected edges, adapted one stimulus at a time.

    Edges are kept as each row's neighbour set, so an update costs O(N·d) in numpy (matching)
    plus O(degree) in Python, not O(edges); removing nodes renumbers the rows in order.

    Both options off reproduce the paper's three steps. `adapt_rate` ε > 0 adds the original ITM's
    winner adaptation w_n += ε(x − w_n) after matching; `remove_close_second` adds the original
    ITM's rule "if ‖w_n − w_n'‖ < e_max / 2, remove n'" at the end of node adaptation (applied
    whether or not a node was inserted, as in the original). Nodes other than n left without edges
    by that rule are removed with n', as in step 2; a map cut to one node regrows by the
    first-two-stimuli rule.
    """

    def __init__(
        self, e_max: float, *, adapt_rate: float = 0.0, remove_close_second: bool = False
    ) -> None:
        if e_max <= 0.0 or not 0.0 <= adapt_rate <= 1.0:
            raise ValueError(f"need e_max > 0 and 0 <= adapt_rate <= 1, got {e_max}, {adapt_rate}")
        self.e_max = e_max
        self.adapt_rate = adapt_rate
        self.remove_close_second = remove_close_second
        self.nodes = np.zeros((0, 0), dtype=np.float64)  # (n, d) weight vectors w_i
        self.ids = np.zeros(0, dtype=np.int64)  # stable id of each row, never reused
        self.removed_ids = np.zeros(0, dtype=np.int64)  # ids the last update removed
        self._adjacent: list[set[int]] = []  # N(i) of each row i
        self._next_id = 0

    def __len__(self) -> int:
        return len(self.nodes)

    @property
    def edges(self) -> set[tuple[int, int]]:
        """The undirected edges as (i, j) row pairs with i < j (a new set)."""
        return {(i, j) for i, adjacent in enumerate(self._adjacent) for j in adjacent if i < j}

    def update(self, x: np.ndarray) -> int:
        """Adapt the map to stimulus x; return the row of the winning node n (valid afterwards).

        The ids of the nodes it removed are in `removed_ids` until the next update.
        """
        x = self._check(x)
        self.removed_ids = np.zeros(0, dtype=np.int64)
        if len(self.nodes) < 2:  # the map starts with two connected nodes: the first two stimuli
            v = self._add_node(x)
            if v == 1:
                self._connect(0, 1)
            return v

        # 1. Matching: nearest node n and second nearest n' (the lower row on a tie).
        distances = self._distances(x)
        n = int(np.argmin(distances))
        distances[n] = np.inf
        n2 = int(np.argmin(distances))
        if self.adapt_rate > 0.0:  # original ITM's winner adaptation (off in the paper)
            self.nodes[n] += self.adapt_rate * (x - self.nodes[n])
        w_n, w_n2 = self.nodes[n], self.nodes[n2]

        # 2. Edge adaptation: connect n and n'; drop edges (n, m) whose Thales sphere contains n'.
        self._connect(n, n2)
        doomed: set[int] = set()
        for m in self.neighbours(n) - {n2}:
            if np.dot(w_n - w_n2, self.nodes[m] - w_n2) < 0.0:
                self._disconnect(n, m)
                if not self._adjacent[m]:
                    doomed.add(m)

        # 3. Node adaptation: add v = x, connected to n, if x lies outside the Thales sphere
        # through n and n' and farther than e_max from n.
        if np.dot(w_n - x, w_n2 - x) > 0.0 and np.linalg.norm(x - w_n) > self.e_max:
            self._connect(n, self._add_node(x))
        # Original ITM: a second winner closer than e_max / 2 is removed (off in the paper).
        if self.remove_close_second and np.linalg.norm(w_n - w_n2) < 0.5 * self.e_max:
            neighbours = self.neighbours(n2)
            for m in neighbours:
                self._disconnect(n2, m)
            doomed |= {n2} | {m for m in neighbours - {n} if not self._adjacent[m]}
        return self._remove_nodes(doomed, keep=n)

    def nearest(self, x: np.ndarray) -> int:
        """Row of the node nearest to x, without adapting the map."""
        x = self._check(x)
        if not len(self.nodes):
            raise ValueError("the map has no nodes yet")
        return int(np.argmin(self._distances(x)))

    def neighbours(self, i: int) -> set[int]:
        """N(i): rows connected to row i (a new set)."""
        return set(self._adjacent[i])

    def state_dict(self) -> dict:
        """Nodes, edges (k, 2) int64, ids and the id counter as numpy arrays and scalars."""
        return {
            "e_max": self.e_max,
            "adapt_rate": self.adapt_rate,
            "remove_close_second": self.remove_close_second,
            "nodes": self.nodes.copy(),
            "edges": np.array(sorted(self.edges), dtype=np.int64).reshape(-1, 2),
            "ids": self.ids.copy(),
            "next_id": self._next_id,
        }

    def load_state_dict(self, d: dict) -> None:
        """Restore a `state_dict` (options included)."""
        nodes = np.asarray(d["nodes"], dtype=np.float64)
        ids = np.asarray(d["ids"], dtype=np.int64)
        edges = np.asarray(d["edges"], dtype=np.int64).reshape(-1, 2)
        if nodes.ndim != 2 or ids.shape != (len(nodes),):
            raise ValueError(f"bad ITM state: nodes {nodes.shape}, ids {ids.shape}")
        if edges.size and not (np.all(edges[:, 0] < edges[:, 1]) and edges.max() < len(nodes)):
            raise ValueError("ITM edges must be (i, j) rows with 0 <= i < j < number of nodes")
        if len(np.unique(ids)) != len(ids) or (len(ids) and ids.max() >= int(d["next_id"])):
            raise ValueError("ITM ids must be unique and below next_id")
        self.e_max = float(d["e_max"])
        self.adapt_rate = float(d["adapt_rate"])
        self.remove_close_second = bool(d["remove_close_second"])
        self.nodes, self.ids, self._next_id = nodes.copy(), ids.copy(), int(d["next_id"])
        self.removed_ids = np.zeros(0, dtype=np.int64)
        self._adjacent = [set() for _ in range(len(nodes))]
        for i, j in edges:
            self._connect(int(i), int(j))

    def _check(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        if x.ndim != 1 or (len(self.nodes) and x.shape[0] != self.nodes.shape[1]):
            raise ValueError(
                f"stimulus must be a vector of size {self.nodes.shape[1]}, got {x.shape}"
            )
        if not np.all(np.isfinite(x)):
            raise ValueError("stimulus must be finite")
        return x

    def _distances(self, x: np.ndarray) -> np.ndarray:
        return np.linalg.norm(self.nodes - x, axis=1)

    def _add_node(self, w: np.ndarray) -> int:
        self.nodes = np.vstack([self.nodes.reshape(-1, len(w)), w])
        self.ids = np.append(self.ids, self._next_id)
        self._adjacent.append(set())
        self._next_id += 1
        return len(self.nodes) - 1

    def _connect(self, i: int, j: int) -> None:
        self._adjacent[i].add(j)
        self._adjacent[j].add(i)

    def _disconnect(self, i: int, j: int) -> None:
        self._adjacent[i].discard(j)
        self._adjacent[j].discard(i)

    def _remove_nodes(self, rows: set[int], keep: int) -> int:
        """Delete edgeless `rows`, renumber the rest and return the new row of `keep`."""
        if not rows:
            return keep
        gone = sorted(rows)
        survivors = np.setdiff1d(np.arange(len(self.nodes)), gone)
        new_row = {int(old): new for new, old in enumerate(survivors)}
        self.removed_ids = self.ids[gone]
        self.nodes, self.ids = self.nodes[survivors], self.ids[survivors]
        self._adjacent = [{new_row[j] for j in self._adjacent[old]} for old in survivors]
        return new_row[keep]
