<?xml version="1.0"?>
<opencv_storage>
<image_width>640</image_width>
<image_height>480</image_height>
<M1 type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    812.29999999999995 0. 331.19999999999999 0. 810.89999999999998
    244.90000000000001 0. 0. 1.</data></M1>
<D1 type_id="opencv-matrix">
  <rows>1</rows>
  <cols>8</cols>
  <dt>d</dt>
  <data>
    -0.20999999999999999 0.083000000000000004 0. 0. 0. 0. 0. 0.031</data></D1>
<M2 type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    806.10000000000002 0. 309.69999999999999 0. 805.20000000000005
    236.09999999999999 0. 0. 1.</data></M2>
<D2 type_id="opencv-matrix">
  <rows>1</rows>
  <cols>8</cols>
  <dt>d</dt>
  <data>
    -0.19 0.060999999999999999 0. 0. 0. 0. 0. 0.024</data></D2>
<R type_id="opencv-matrix">
  <rows>3</rows>
  <cols>3</cols>
  <dt>d</dt>
  <data>
    0.99856385837098294 -0.013279442621155718 -0.051902573721608447
    0.012707585320913635 0.99985503617388971 -0.011332427499060502
    0.052045538046668963 0.010656596144228947 0.9985878523835805</data></R>
<T type_id="opencv-matrix">
  <rows>3</rows>
  <cols>1</cols>
  <dt>d</dt>
  <data>
    -0.1203 0.0020999999999999999 0.0035000000000000001</data></T>
</opencv_storage>
