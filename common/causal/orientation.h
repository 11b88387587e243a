// Orientation rules for PAGs (Zhang 2008's R0-R10), as IntelLabs/causality-lab implements them.
//
// Every rule visits nodes in the order causality-lab does: the node set (ascending) for the outer
// loops, and for everything drawn from a Python set (a node's mark sets, their copies, unions,
// intersections, differences and comprehensions) that set's iteration order, reproduced with
// PySet from the Pag's mark sets (pag.h). Marks are edited in place, so later steps of the same
// scan see earlier edits; where the reference takes a snapshot of a set before a loop, so do we, and
// every mark the reference writes is written, in the same order, even when it does not change (a
// write moves the node within a mark set, which later iterations see).
//
// Each rule returns true when it wrote a mark (even if the write did not change the mark), which is
// what the fixpoint loop of MaximallyOrient uses, as in the reference.
#ifndef AVDRL_COMMON_CAUSAL_ORIENTATION_H_
#define AVDRL_COMMON_CAUSAL_ORIENTATION_H_

#include <functional>
#include <initializer_list>
#include <optional>
#include <vector>

#include "common/causal/pag.h"
#include "common/causal/sepset.h"

namespace avdrl::causal {

// R0: for every z and non-adjacent pair x, y of its neighbours with z not in sepset(x, y), put
// arrowheads at z on x-z and y-z. Only adds arrowheads, so conflicting v-structures give <->.
// REQUIRES: sepsets.num_nodes() == pag->num_nodes().
void OrientVStructures(const SeparationSets& sepsets, Pag* pag);

// Single rules. R4 needs the separating sets (of the discriminating path's start and C).
bool OrientRule1(Pag* pag);
bool OrientRule2(Pag* pag);
bool OrientRule3(Pag* pag);
bool OrientRule4(const SeparationSets& sepsets, Pag* pag);
bool OrientRule5(Pag* pag);
bool OrientRule6(Pag* pag);
bool OrientRule7(Pag* pag);
bool OrientRule8(Pag* pag);
bool OrientRule9(Pag* pag);
// causality-lab's R10: the two paths out of A are searched as uncovered paths <A, E, ..., B, C> and
// <A, F, ..., D, C> with plain adjacency between consecutive inner nodes, not Zhang's uncovered
// potentially directed paths.
bool OrientRule10(Pag* pag);

// Runs full passes over `rules` (numbers 1..10, in the given order) until a pass writes nothing.
// REQUIRES: every rule number is in 1..10.
void MaximallyOrient(std::initializer_list<int> rules, const SeparationSets& sepsets, Pag* pag);

// --- Graph queries the rules and ICD use --------------------------------------------------------------

// The edge condition between consecutive inner nodes of an uncovered path.
using EdgeCondition = std::function<bool(int, int)>;

// causality-lab's uncovered-path search: a path x, nx, ..., ny, y whose consecutive triples are
// unshielded and whose consecutive inner pairs satisfy `condition` (adjacency when empty). Returns the
// inner nodes nx..ny of the first path of its depth-first search (extensions in Python's set order),
// or nullopt. When nx == ny it returns {nx} without any check (the reference's special case); the
// edges x-nx and ny-y are never checked.
std::optional<std::vector<int>> FindUncoveredPath(const Pag& pag, int x, int y, int nx, int ny,
                                                  const EdgeCondition& condition = {});

// The start D of a discriminating path <D, ..., A, B, C> for B, searched breadth-first from A
// through nodes that are bidirected to the previous one and parents of C; -1 when there is none.
// The first start found in the reference's set order is returned (there may be several).
int FindDiscriminatingPathStart(const Pag& pag, int a, int b, int c);

// The reference's possible children of `parent` among `pool` (a set comprehension over `pool`), and
// its possible parents of `child`.
PySet PossibleChildrenIn(const Pag& pag, int parent, const PySet& pool);
PySet PossibleParentsIn(const Pag& pag, int child, const PySet& pool);

// is_possible_ancestor[z] for every node z: there is a path z = u0, ..., uk = target (k >= 1) where
// each u(m) is a possible parent of u(m+1). The entry of the target itself is false.
std::vector<bool> PossibleAncestors(const Pag& pag, int target);

// The middle node may be a collider on x - middle - y: x != y, both edges exist, and x, y are adjacent
// or the middle node has arrowheads from both.
bool IsPossibleCollider(const Pag& pag, int x, int middle, int y);

}  // namespace avdrl::causal

#endif  // AVDRL_COMMON_CAUSAL_ORIENTATION_H_
