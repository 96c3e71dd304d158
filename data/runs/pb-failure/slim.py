# slim.py SRC DST: copy a result file without /mesh (the mesh is rebuilt from the seed).
import sys, h5py
src, dst = sys.argv[1], sys.argv[2]
with h5py.File(src, 'r', locking=False) as a, h5py.File(dst, 'w') as b:
    for k, v in a.attrs.items(): b.attrs[k] = v
    for g in a.keys():
        if g != 'mesh': a.copy(g, b)
    if 'mesh' in a:
        m = b.create_group('mesh_attrs')
        for k, v in a['mesh'].attrs.items(): m.attrs[k] = v
