/* The first-order lag of stagedecouple.studies.band_filter, compiled.
 *
 * For each of R rows of K samples, y[0] = 0 and y[k] = p y[k-1] + v[k-1]: the section
 * scipy.signal.lfilter([0, 1], [1, -p], v) computes, with the same operations in the same
 * order (so the same numbers), without importing scipy.signal (1.3 s of CPU here, most of
 * it scipy.stats, which scipy.signal imports). Plain C99 and the CPython buffer protocol;
 * the GIL is released while it runs.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

/* built with -ffp-contract=off (setup.py): x + p y rounded twice, as lfilter rounds it */

static void lag_rows(const double *v, double *y, Py_ssize_t rows, Py_ssize_t k, double p)
{
    for (Py_ssize_t r = 0; r < rows; r++) {
        const double *vr = v + r * k;
        double *yr = y + r * k, state = 0.0;
        for (Py_ssize_t i = 0; i < k; i++) {
            yr[i] = state;
            state = vr[i] + p * state;
        }
    }
}

static PyObject *lag(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer v, y;
    Py_ssize_t rows, k;
    double p;
    if (!PyArg_ParseTuple(args, "y*nndw*", &v, &rows, &k, &p, &y))
        return NULL;
    PyObject *result = NULL;
    const Py_ssize_t bytes = rows * k * (Py_ssize_t)sizeof(double);
    if (rows < 0 || k < 0 || v.itemsize != 8 || y.itemsize != 8 || v.len != bytes
        || y.len != bytes) {
        PyErr_Format(PyExc_ValueError, "lag: v and y must hold %zd x %zd doubles", rows, k);
    } else {
        Py_BEGIN_ALLOW_THREADS
        lag_rows(v.buf, y.buf, rows, k, p);
        Py_END_ALLOW_THREADS
        result = Py_None;
        Py_INCREF(result);
    }
    PyBuffer_Release(&v);
    PyBuffer_Release(&y);
    return result;
}

static PyMethodDef methods[] = {
    {"lag", lag, METH_VARARGS,
     "lag(v, rows, k, p, y): y[r, 0] = 0, y[r, i] = p y[r, i-1] + v[r, i-1], rows x k doubles."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_lag",
                                    "The compiled first-order lag.", -1, methods};

PyMODINIT_FUNC PyInit__lag(void) { return PyModule_Create(&module); }
