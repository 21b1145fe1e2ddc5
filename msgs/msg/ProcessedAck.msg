# Sent by every SeaFuse node on /seafuse/ack after it has finished with one input message
# (processed or rejected). `seafuse bag play --lockstep` waits for these before sending the next
# message, which makes a replay deterministic on any machine.
# header.stamp : the stamp of the input message (its header stamp, or the bag receive time).
std_msgs/Header header
# Fully qualified node name (e.g. "/icp_aligner") and the input topic it consumed.
string node
string topic
# False when the message was rejected (see the node's /diagnostics for the reason).
bool accepted
