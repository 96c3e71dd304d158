# graft.py SLIM FRESH: put the steps, final state and root attributes of SLIM (a result
# file without /mesh) into FRESH (a new file of the same command, whose /mesh was rebuilt
# from the seed), so that `crack run --resume FRESH` continues SLIM's run.
import sys, h5py
slim, fresh = sys.argv[1], sys.argv[2]
with h5py.File(slim, 'r') as a, h5py.File(fresh, 'r+') as b:
    for k in list(b.attrs.keys()):
        del b.attrs[k]
    for k, v in a.attrs.items():
        b.attrs[k] = v
    for g in a.keys():
        if g == 'mesh_attrs':
            continue
        if g in b:
            del b[g]
        a.copy(g, b)
