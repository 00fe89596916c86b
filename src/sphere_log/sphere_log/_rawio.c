/*
 * sphere_log._rawio: batch take and batch publish of serialized messages through rcl.
 *
 * rclpy costs tens of microseconds per message in Python; the recorder and the benchmark's
 * feeder call these once per batch instead. Handles are the addresses rclpy exposes as
 * ``Subscription.handle.pointer`` / ``Publisher.handle.pointer`` (rcl_subscription_t*,
 * rcl_publisher_t*); the caller keeps the rclpy objects alive while calling.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <time.h>

#include <rcl/error_handling.h>
#include <rcl/publisher.h>
#include <rcl/subscription.h>
#include <rcutils/allocator.h>
#include <rmw/serialized_message.h>
#include <rmw/types.h>

static PyObject *
take_batch(PyObject *self, PyObject *args)
{
  unsigned long long address;
  Py_ssize_t limit;
  if (!PyArg_ParseTuple(args, "Kn", &address, &limit)) {
    return NULL;
  }
  const rcl_subscription_t *sub = (const rcl_subscription_t *)(uintptr_t)address;
  rcutils_allocator_t alloc = rcutils_get_default_allocator();
  rcl_serialized_message_t msg = rmw_get_zero_initialized_serialized_message();
  if (rmw_serialized_message_init(&msg, 1024, &alloc) != RMW_RET_OK) {
    return PyErr_NoMemory();
  }
  PyObject *out = PyList_New(0);
  for (Py_ssize_t k = 0; out != NULL && k < limit; ++k) {
    rmw_message_info_t info = rmw_get_zero_initialized_message_info();
    rcl_ret_t ret;
    Py_BEGIN_ALLOW_THREADS
    ret = rcl_take_serialized_message(sub, &msg, &info, NULL);
    Py_END_ALLOW_THREADS
    if (ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED) {
      break;
    }
    if (ret != RCL_RET_OK) {
      PyErr_Format(PyExc_RuntimeError, "rcl_take_serialized_message failed: %s",
                   rcl_get_error_string().str);
      rcl_reset_error();
      Py_CLEAR(out);
      break;
    }
    PyObject *item = Py_BuildValue("(y#LLK)", (const char *)msg.buffer,
                                   (Py_ssize_t)msg.buffer_length,
                                   (long long)info.received_timestamp,
                                   (long long)info.source_timestamp,
                                   (unsigned long long)info.publication_sequence_number);
    if (item == NULL || PyList_Append(out, item) != 0) {
      Py_XDECREF(item);
      Py_CLEAR(out);
      break;
    }
    Py_DECREF(item);
  }
  rmw_serialized_message_fini(&msg);
  return out;
}

static long long
now_ns(void)
{
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static PyObject *
publish_batch(PyObject *self, PyObject *args)
{
  unsigned long long address;
  PyObject *items;
  long long period_ns;
  if (!PyArg_ParseTuple(args, "KOL", &address, &items, &period_ns)) {
    return NULL;
  }
  const rcl_publisher_t *pub = (const rcl_publisher_t *)(uintptr_t)address;
  PyObject *seq = PySequence_Fast(items, "publish_batch needs a sequence of bytes");
  if (seq == NULL) {
    return NULL;
  }
  Py_ssize_t n = PySequence_Fast_GET_SIZE(seq);
  long long start = now_ns();
  for (Py_ssize_t k = 0; k < n; ++k) {
    PyObject *item = PySequence_Fast_GET_ITEM(seq, k);
    char *data;
    Py_ssize_t size;
    if (PyBytes_AsStringAndSize(item, &data, &size) != 0) {
      Py_DECREF(seq);
      return NULL;
    }
    rcl_serialized_message_t msg = rmw_get_zero_initialized_serialized_message();
    msg.buffer = (uint8_t *)data;
    msg.buffer_length = (size_t)size;
    msg.buffer_capacity = (size_t)size;
    rcl_ret_t ret;
    Py_BEGIN_ALLOW_THREADS
    if (period_ns > 0) {
      long long due = start + k * period_ns;
      while (now_ns() < due) {
      }
    }
    ret = rcl_publish_serialized_message(pub, &msg, NULL);
    Py_END_ALLOW_THREADS
    if (ret != RCL_RET_OK) {
      PyErr_Format(PyExc_RuntimeError, "rcl_publish_serialized_message failed: %s",
                   rcl_get_error_string().str);
      rcl_reset_error();
      Py_DECREF(seq);
      return NULL;
    }
  }
  Py_DECREF(seq);
  return PyFloat_FromDouble((double)(now_ns() - start) * 1e-9);
}

static PyMethodDef methods[] = {
  {"take_batch", take_batch, METH_VARARGS,
   "take_batch(subscription_pointer, limit) -> [(data, received_ns, source_ns, sequence)]\n"
   "Take up to limit serialized messages waiting on an rcl subscription."},
  {"publish_batch", publish_batch, METH_VARARGS,
   "publish_batch(publisher_pointer, [bytes, ...], period_ns) -> seconds\n"
   "Publish serialized messages, one every period_ns (0: as fast as possible)."},
  {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {
  PyModuleDef_HEAD_INIT, "_rawio", "Batch take and publish of serialized messages (rcl).",
  -1, methods
};

PyMODINIT_FUNC
PyInit__rawio(void)
{
  return PyModule_Create(&module);
}
