<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile that every touchsdf node loads (touchsdf_msgs_py.node_main), unless
  FASTRTPS_DEFAULT_PROFILES_FILE already names a file of the user's own.

  A service answers on a reply topic of its own. A client that has just been created can send its
  request before the server has matched the client's reply reader: discovery is asynchronous, and
  a loaded machine (a 2-core CI runner, a node just started among several) can take longer than
  Fast DDS's default 100 ms. The server then drops the answer ("failed to send response (timeout):
  client will not receive response") and the caller waits until its own timeout, e.g. a touch
  that happened but whose answer never came. rmw_fastrtps waits up to the reply writer's
  max_blocking_time for that match (the profile named "service" applies to every service's reply
  writer, rmw_fastrtps >= 7.5: Jazzy and later); here 2 s. It only delays an answer whose client is not matched yet;
  other writers keep Fast DDS's defaults.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="service">
      <qos>
        <reliability>
          <max_blocking_time>
            <sec>2</sec>
            <nanosec>0</nanosec>
          </max_blocking_time>
        </reliability>
      </qos>
    </data_writer>
  </profiles>
</dds>
